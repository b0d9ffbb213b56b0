;;; (mpr stdlib) -- everything at once: the kernel, vectors, CSG,
;;; transforms, shapes, text, libfive's utilities and the script evaluator
;;; (load-scheme-shape, Studio's set-bounds! ...).
;;;
;;;     (use-modules (mpr stdlib))
;;;     (define part (difference (box #[-1 -1 -1] #[1 1 1]) (sphere 1.2)))
;;;
;;; Scripts evaluated by load-shape or mpr-scm-to-vm, and the mpr-repl
;;; prompt, see these bindings without importing anything (sandboxed
;;; scripts all but the ones that do I/O: see %unsafe-names in (mpr
;;; script); a new export that reads or writes files, renders or opens
;;; devices must be listed there).

(define-module (mpr stdlib)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:use-module (mpr csg)
  #:use-module (mpr transforms)
  #:use-module (mpr shapes)
  #:use-module (mpr text)
  #:use-module (mpr util)
  #:use-module (mpr script)
  #:use-module (srfi srfi-1))

(define %stdlib-modules
  '((mpr kernel) (mpr vec) (mpr csg) (mpr transforms) (mpr shapes) (mpr text)
    (mpr util) (mpr script)))

;; Re-export every public binding of the modules above.
(module-re-export!
 (current-module)
 (append-map (lambda (name)
               (module-map (lambda (sym var) sym) (resolve-interface name)))
             %stdlib-modules))
