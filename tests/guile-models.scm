;;; guile-models.scm -- the shared benchmark models: each NAME.scm, evaluated
;;; by the Scheme front end, is the same tree (the same hash-consed node) as
;;; NAME.vm, NAME.sexp and NAME.frep read by the C parsers.  Skipped when
;;; MPR_MODELS is not set.

(use-modules (srfi srfi-64) (mpr stdlib) (mpr script))

(test-begin "guile-models")

(define models (getenv "MPR_MODELS"))
(define names '("hello-world" "bear" "architecture" "gears-2d" "gears-3d" "text"))

(if (not (and models (not (string-null? models))
              (file-exists? (string-append models "/hello-world.scm"))))
    (tap-skip "shared models" "MPR_MODELS is not set")
    (for-each
     (lambda (name)
       (let* ((base (string-append models "/" name))
              (scm (load-shape (string-append base ".scm"))))
         (test-assert (string-append name ".scm is a shape") (shape? scm))
         (for-each
          (lambda (ext)
            (let ((file (string-append base ext)))
              (if (file-exists? file)
                  (test-assert (string-append name ".scm is the same tree as " name ext)
                    (shape-equal? scm (load-shape file)))
                  (tap-skip (string-append name ext) "file missing"))))
          '(".vm" ".sexp" ".frep"))
         (test-assert (string-append name " prints back to the same tree")
           (shape-equal? scm (string->shape (shape->string scm 'vm) 'vm)))))
     names))

(test-end "guile-models")
