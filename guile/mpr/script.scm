;;; (mpr script) -- evaluating model scripts: libmpr's .scm files and
;;; libfive Studio's .io files.
;;;
;;; A script is Scheme code read as libfive reads it ([x y z] makes a vector,
;;; {a + b} is infix, #0.2 is a free-variable literal) and evaluated top-level
;;; form by top-level form in a fresh module that sees the standard library.
;;; As in Studio, every top-level expression whose value is a shape is drawn
;;; (a form returning several values contributes each), and the settings
;;; set-bounds!, set-resolution! and set-quality! are recorded.  The result
;;; is a script record: its shapes, their union, and the settings.
;;;
;;; Scripts are untrusted by default: they run in a sandbox module (Guile's
;;; (ice-9 sandbox) bindings: no files, no processes, no global mutation, no
;;; module system) with a wall-clock time limit, an allocation limit and a
;;; stack limit.  #:trusted? #t (mpr-render --trusted) evaluates them with all
;;; of Guile and no limits.
;;;
;;; Errors are reported as FILE:LINE:COL: message, pointing at the top-level
;;; form (or the binding of a large lambda-shape, see below) being evaluated
;;; when it happened.
;;;
;;; Large machine-written models, such as (lambda-shape (x y z) (let* ((v0
;;; ...) ... (v6000 ...)) v6000)), take quadratic time in Guile's expander
;;; when expanded as one form (a let* of 6000 bindings takes seconds).  Such
;;; a form, with distinct binding names, is evaluated binding by binding as
;;; top-level definitions in a child module instead, which means the same
;;; and takes linear time.

(define-module (mpr script)
  #:use-module (ice-9 match)
  #:use-module (ice-9 exceptions)
  #:use-module (ice-9 sandbox)
  #:use-module (system vm vm)
  #:use-module (srfi srfi-1)
  #:use-module (srfi srfi-9)
  #:use-module (srfi srfi-11)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:export (load-scheme-shape
            read-scheme-shape
            load-scheme-script
            read-scheme-script
            script? script-file script-shapes script-shape script-values script-settings
            script-bounds script-resolution script-quality script-studio?
            script-variables script-view script-size script-header
            set-bounds! set-resolution! set-quality!
            current-script-settings make-script-settings settings-bounds
            script-trusted? script-time-limit script-allocation-limit
            script-stack-limit
            make-script-module make-sandbox-script-module
            read-script-form
            exception->string))

;;; ------------------------------------------------------------------
;;; Studio's settings

(define-record-type <settings>
  (%make-settings bounds resolution quality used?)
  settings?
  (bounds settings-bounds set-settings-bounds!)
  (resolution settings-resolution set-settings-resolution!)
  (quality settings-quality set-settings-quality!)
  (used? settings-used? set-settings-used!))

(define (make-script-settings)
  "A fresh record of Studio's settings (bounds, resolution, quality), all
unset."
  (%make-settings #f #f #f #f))

(define-syntax-rule (define-documented-parameter name init doc)
  (define name
    (let ((p (make-parameter init)))
      (set-object-property! p 'documentation doc)
      p)))

(define-documented-parameter current-script-settings (make-script-settings)
  "A parameter: the settings record that set-bounds! and friends change.
Within a script, the script's own; outside (at the REPL) one record for the
session, which show takes its default bounds from.")

(define (setting-error who fmt . args)
  (scm-error 'wrong-type-arg who fmt args #f))

(define (set-bounds! lower upper)
  "Studio's set-bounds!: the region to draw, from the corner LOWER to the
corner UPPER, two 3D vectors of numbers, [xmin ymin zmin] [xmax ymax zmax].
mpr-render uses it as the default view."
  (unless (and (vec3? lower) (vec3? upper))
    (setting-error "set-bounds!" "the bounds must be two vec3, not ~s and ~s" lower upper))
  (let ((lo (vec->list lower)) (hi (vec->list upper)))
    (unless (every real? (append lo hi))
      (setting-error "set-bounds!" "the bounds must be numbers, not ~s and ~s" lower upper))
    (unless (every < lo hi)
      (setting-error "set-bounds!" "each lower bound must be below its upper bound: ~s ~s"
                     lower upper))
    (let ((s (current-script-settings)))
      (set-settings-bounds! s (map (lambda (a b) (cons (exact->inexact a) (exact->inexact b))) lo hi))
      (set-settings-used! s #t))
    *unspecified*))

(define (set-resolution! res)
  "Studio's set-resolution!: the resolution RES in samples per unit (the
reciprocal of the smallest feature).  mpr-render derives its default image
size from it and the bounds; meshes use it as their voxel density."
  (unless (and (real? res) (> res 0))
    (setting-error "set-resolution!" "the resolution must be a positive number, not ~s" res))
  (let ((s (current-script-settings)))
    (set-settings-resolution! s res)
    (set-settings-used! s #t))
  *unspecified*)

(define (set-quality! q)
  "Studio's set-quality!: the mesh quality Q, from 1 to 11 (how eagerly a
mesher may merge triangles).  Recorded for meshes; images do not use it."
  (unless (and (real? q) (<= 1 q 11))
    (setting-error "set-quality!" "the quality must be a number from 1 to 11, not ~s" q))
  (let ((s (current-script-settings)))
    (set-settings-quality! s q)
    (set-settings-used! s #t))
  *unspecified*)

;;; ------------------------------------------------------------------
;;; The result of a script

(define-record-type <script>
  (make-script file shapes values settings studio? variables)
  script?
  (file script-file)
  (shapes script-shapes)
  (values script-values)
  (settings script-settings)
  (studio? script-studio?)
  (variables script-variables))

(define (script-shape script)
  "The shape a script draws: its one top-level shape, or the union of all of
them (Studio draws each; an image shows their union)."
  (match (script-shapes script)
    ((s) s)
    (shapes (reduce (lambda (b a) (min a b)) #f shapes))))

(define (script-bounds script)
  "The bounds the script set with set-bounds!, as ((X0 . X1) (Y0 . Y1) (Z0
. Z1)), or #f."
  (settings-bounds (script-settings script)))

(define (script-resolution script)
  "The resolution the script set with set-resolution!, or #f."
  (settings-resolution (script-settings script)))

(define (script-quality script)
  "The quality the script set with set-quality!, or #f."
  (settings-quality (script-settings script)))

(define (script-view script)
  "How the script is best drawn: 3d for a Studio script (a .io file, or one
that calls set-bounds!, set-resolution! or set-quality!) whose shape depends
on z, 2d for one whose shape does not, #f for other scripts (the renderer's
default)."
  (and (script-studio? script)
       (if (memq 'z (shape-variables (script-shape script))) '3d '2d)))

(define %max-size 4096)

(define (script-size script)
  "The image size (W H D) in pixels that the script's settings call for:
the resolution times the extent of the bounds on each axis (bounds [-1, 1]
when only the resolution is set), or 512 pixels along the longest axis
when only the bounds are set; scaled down to fit 4096 pixels.  #f when the
script set neither."
  (let* ((bounds (script-bounds script))
         (res (script-resolution script))
         (extents (map (lambda (b) (- (cdr b) (car b)))
                       (or bounds '((-1. . 1.) (-1. . 1.) (-1. . 1.))))))
    (and (or bounds res)
         (let* ((wanted (if res
                            (map (lambda (e) (* res e)) extents)
                            (map (lambda (e) (* 512 (/ e (apply max extents)))) extents)))
                (k (min 1 (/ %max-size (apply max wanted)))))
           (map (lambda (n) (max 1 (inexact->exact (round (* n k))))) wanted)))))

(define (script-header script)
  "The lines that mpr-scm-to-vm writes before the model, as one string: '#
mpr-script KEY VALUE...' comments (so the .vm stays valid) that tell
mpr-render the number of shapes, the bounds, resolution, quality, size
and view of the script."
  (define (line key . vals)
    (string-append "# mpr-script " key
                   (string-concatenate (map (lambda (v) (string-append " " (num->string v))) vals))
                   "\n"))
  (define (num->string v)
    (cond ((string? v) v)
          ((symbol? v) (symbol->string v))
          ((and (exact? v) (integer? v)) (number->string v))
          (else (number->string (exact->inexact v)))))
  (string-append
   (line "shapes" (length (script-shapes script)))
   (match (script-bounds script)
     (((x0 . x1) (y0 . y1) (z0 . z1)) (line "bounds" x0 x1 y0 y1 z0 z1))
     (#f ""))
   (if (script-resolution script) (line "resolution" (script-resolution script)) "")
   (if (script-quality script) (line "quality" (script-quality script)) "")
   (match (script-size script)
     ((w h d) (line "size" w h d))
     (#f ""))
   (if (script-view script) (line "view" (script-view script)) "")))

;;; ------------------------------------------------------------------
;;; Error messages

(define (exception->string exn)
  "A one-line description of the exception EXN, in the words Guile uses."
  (let ((kind (exception-kind exn)) (args (exception-args exn)))
    (match (cons kind args)
      (('syntax-error who message props form subform . _)
       (format #f "syntax error~a: ~a~a"
               (if who (format #f " in ~a" who) "")
               message
               (if (or subform form) (format #f " in form ~s" (or subform form)) "")))
      ((_ who (? string? fmt) (? list? fargs) . _)
       (let ((msg (catch #t
                    (lambda () (apply simple-format #f fmt fargs))
                    (lambda _ fmt))))
         (if (and who (not (eq? kind 'read-error)))
             (format #f "In procedure ~a: ~a" who msg)
             msg)))
      (_
       (cond
        ((and (exception-with-message? exn) (exception-with-irritants? exn)
              (pair? (exception-irritants exn)))
         (string-join (cons (exception-message exn)
                            (map (lambda (i) (format #f "~s" i)) (exception-irritants exn)))
                      " "))
        ((exception-with-message? exn) (exception-message exn))
        (else (format #f "~a: ~s" kind args)))))))

(define (form-where form)
  ;; The source properties of FORM (an alist, maybe empty).
  (if (pair? form) (source-properties form) '()))

(define (location-string file where)
  ;; FILE:LINE:COL (1-based) of the source properties WHERE, or FILE:1:1.
  (format #f "~a:~a:~a" file
          (+ 1 (or (assq-ref where 'line) 0))
          (+ 1 (or (assq-ref where 'column) 0))))

(define (script-error file where message)
  (scm-error 'mpr-error "load-scheme-shape" "~a"
             (list (string-append (location-string file where) ": " message))
             (list 'MPR_ERR_INVALID)))

(define (read-error? exn)
  (eq? (exception-kind exn) 'read-error))

(define (syntax-error-where exn)
  ;; The source position a syntax error names: its own, or that of the
  ;; innermost offending form that has one.
  (match (cons (exception-kind exn) (exception-args exn))
    (('syntax-error who message props form subform . _)
     (cond ((and (list? props) (assq 'line props)) props)
           ((find (lambda (f) (and (pair? f) (pair? (source-properties f))))
                  (list subform form))
            => source-properties)
           (else #f)))
    (_ #f)))

(define (limit-message exn)
  ;; The message for a sandbox limit, or #f if EXN is not one.
  (match (cons (exception-kind exn) (exception-args exn))
    (('limit-exceeded _ "Time limit exceeded" . _)
     (format #f "the script ran past its time limit of ~a s (raise it with --time-limit, or run a trusted script with --trusted)"
             (script-time-limit)))
    (('limit-exceeded . _)
     (format #f "the script allocated more than its limit of ~a bytes (run a trusted script with --trusted)"
             (script-allocation-limit)))
    (('mpr-script-stack-overflow . _)
     (format #f "stack overflow: the script recursed deeper than its stack limit of ~a bytes (run a trusted script with --trusted)"
             (script-stack-limit)))
    (_ #f)))

(define (evaluate file where thunk)
  ;; Run THUNK; turn any exception into FILE:LINE:COL: message, at the
  ;; source position WHERE (unless a syntax error names a better one).
  (with-exception-handler
   (lambda (exn)
     (cond ((mpr-error? exn) (script-error file where (mpr-error-message exn)))
           ((limit-message exn) => (lambda (msg) (script-error file where msg)))
           (else (script-error file (or (syntax-error-where exn) where)
                               (exception->string exn)))))
   thunk
   #:unwind? #t))

;;; ------------------------------------------------------------------
;;; Limits and modules

(define-documented-parameter script-trusted? #f
  "A parameter: the default of #:trusted? for read-scheme-script and the
procedures built on it.  #f (the default) evaluates scripts in the sandbox
with the limits below.")

(define-documented-parameter script-time-limit 30
  "A parameter: the seconds of wall-clock time a sandboxed script may take
in all (default 30).")

(define-documented-parameter script-allocation-limit 2000000000
  "A parameter: the bytes a sandboxed script may allocate on Guile's heap in
all (default 2e9).")

(define-documented-parameter script-stack-limit (* 64 1024 1024)
  "A parameter: the bytes of Guile stack a sandboxed script may use (default
64 MiB), so that deep recursion stops with an error instead of growing the
stack without bound.")

;; Bindings of the standard library that touch files, devices or the
;; terminal: not given to sandboxed scripts.  A new export of (mpr stdlib)
;; that does I/O must be added here.
(define %unsafe-names
  '(load-shape save-shape shape-save shape-load
    load-scheme-shape load-scheme-script read-scheme-shape read-scheme-script
    image-write-png render-2d render-3d
    open-backend close-backend call-with-backend backend-open? backend-name
    backend-device backend-available? backend-list
    make-script-module make-sandbox-script-module read-script-form
    current-script-settings script-trusted? script-time-limit
    script-allocation-limit script-stack-limit))

;; Procedures that write to the current output port (which mpr-scm-to-vm
;; points at standard error), so that scripts can print what they compute.
(define %output-names
  '(display write newline write-char simple-format format pk peek))

(define (public-names module-name)
  (module-map (lambda (sym var) sym) (resolve-interface module-name)))

(define (make-sandbox-script-module)
  "A fresh module for untrusted scripts: the pure and impure bindings of
Guile's (ice-9 sandbox) (core syntax, numbers, lists, strings, vectors,
hash tables: no files, ports, processes, module system or global set!),
SRFI-1, ice-9 match, printing to the current output port, the settings,
and the standard library less its I/O (rendering, files, backends)."
  (let ((m (make-sandbox-module
            (append
             all-pure-and-impure-bindings
             (list (cons '(guile) %output-names)
                   (cons '(srfi srfi-1) (public-names '(srfi srfi-1)))
                   '((ice-9 match) match match-lambda match-lambda* match-let match-let*)
                   (cons '(mpr stdlib)
                         (remove (lambda (n) (memq n %unsafe-names))
                                 (public-names '(mpr stdlib)))))))))
    (module-define! m '$bracket-list$ vec-constructor)
    m))

(define (make-script-module)
  "A fresh module for trusted scripts: Guile's default bindings, SRFI-1 and
(mpr stdlib)."
  (let ((m (make-fresh-user-module)))
    (module-use! m (resolve-interface '(srfi srfi-1)))
    (module-use! m (resolve-interface '(mpr stdlib)))
    (module-define! m '$bracket-list$ vec-constructor)
    m))

(define (call-with-limits thunk)
  ;; THUNK under the time, allocation and stack limits.
  (call-with-time-and-allocation-limits
   (script-time-limit) (script-allocation-limit)
   (lambda ()
     (call-with-stack-overflow-handler
      (max 1 (quotient (script-stack-limit) 8))
      thunk
      (lambda () (throw 'mpr-script-stack-overflow))))))

;;; ------------------------------------------------------------------
;;; The reader: libfive's syntax, for scripts only.
;;;
;;; [x y z] reads as ($bracket-list$ x y z), which script modules bind to
;;; vec-constructor (Guile's curly-infix mode with bracket lists, set on the
;;; script's port only, so {a + b} is infix too); #[x y z] makes a vector as
;;; everywhere; #N (a number after #, such as #0.2 or #-1) is a Studio
;;; free-variable literal.

(define (set-script-port-options! port)
  ;; What the reader directive #!curly-infix-and-bracket-lists does, done
  ;; to PORT alone: Guile keeps per-port read options as a port property,
  ;; two bits a field, #b11 meaning "inherit the global option".
  (define (set-field opts field value)
    (logior (ash value field) (logand opts (lognot (ash #b11 field)))))
  (let* ((inherit-all (1- (ash 1 16)))
         (curly-infix-field 12) (square-brackets-field 8))
    (%set-port-property! port 'port-read-options
                         (set-field (set-field inherit-all curly-infix-field 1)
                                    square-brackets-field 0))))

(define (skip-whitespace port)
  (let ((c (peek-char port)))
    (when (and (char? c) (char-whitespace? c))
      (read-char port)
      (skip-whitespace port))))

(define (read-vector-literal chr port)
  ;; #[x y] / #[x y z]: the vector procedure itself heads the form, so the
  ;; form means a vector in any module, the sandbox's included.
  (let loop ((items '()))
    (skip-whitespace port)
    (let ((c (peek-char port)))
      (cond ((eof-object? c) (error "end of file inside #[ ... ]"))
            ((char=? c #\]) (read-char port)
             (match (reverse items)
               ((x y) (list vec2 x y))
               ((x y z) (list vec3 x y z))
               (other (error "#[ ... ] takes two or three components, not" other))))
            (else (loop (cons (read port) items)))))))

(define current-script-variables
  ;; A list of (VAR VALUE LINE COLUMN), most recent first, of the #N
  ;; literals read so far in the current script, or #f outside one.
  (make-parameter #f))

(define (read-variable-literal chr port)
  ;; #0.2: a Studio free variable whose value is 0.2.
  ;; HOOK: with free variables in libmpr (free-variables-supported?), the
  ;; literal is a new variable (make-var) whose value is recorded in the
  ;; script's variables; without them it is the number itself, so that the
  ;; script draws what Studio draws before anything is dragged.
  (unread-char chr port)
  (let* ((line (port-line port)) (column (port-column port))
         (value (read port)))
    (unless (real? value) (error "#N takes a number (a Studio variable), not" value))
    (if (free-variables-supported?)
        (let ((v (make-var value)) (vars (current-script-variables)))
          (when vars (current-script-variables (cons (list v value line column) vars)))
          v)
        value)))

(define %script-hash-procedures
  (cons (cons #\[ read-vector-literal)
        (map (lambda (c) (cons c read-variable-literal))
             (string->list "0123456789-"))))

(define (read-script-form port)
  "Read one datum from PORT as scripts are read: [x y z] vectors, curly
infix, #[x y z] vectors and #N variable literals."
  (set-script-port-options! port)
  (parameterize ((read-hash-procedures (append %script-hash-procedures
                                               (read-hash-procedures))))
    (read port)))

;;; ------------------------------------------------------------------
;;; The fast path for large lambda-shape forms

(define %lambda-shape-threshold 64)

(define (distinct? symbols)
  (let ((seen (make-hash-table)))
    (every (lambda (s) (and (not (hashq-ref seen s)) (hashq-set! seen s #t)))
           symbols)))

(define (big-lambda-shape? form module)
  (match form
    (('lambda-shape ((? symbol? a) (? symbol? b) (? symbol? c))
                    ('let* (((? symbol? names) _) ...) body ..1))
     (and (>= (length names) %lambda-shape-threshold)
          (distinct? names)
          (not (any (lambda (n) (memq n (list a b c))) names))
          ;; lambda-shape must still mean ours in the script's module.
          (let ((v (module-variable module 'lambda-shape)))
            (and v (eq? (variable-ref v)
                        (module-ref (resolve-module '(mpr kernel)) 'lambda-shape))))))
    (_ #f)))

(define (eval-big-lambda-shape file form module)
  (match form
    ((_ (a b c) ('let* bindings body ...))
     ;; A child module that sees MODULE and nothing else (a sandbox's child
     ;; stays in the sandbox).
     (let ((child (make-fresh-user-module)))
       (purify-module! child)
       (module-use! child module)
       (module-define! child a (shape-x))
       (module-define! child b (shape-y))
       (module-define! child c (shape-z))
       (for-each
        (lambda (binding)
          (evaluate file (form-where binding)
                    (lambda () (eval `(define ,@binding) child))))
        bindings)
       (let loop ((body body))
         (let ((v (evaluate file (form-where (car body)) (lambda () (eval (car body) child)))))
           (if (null? (cdr body))
               (evaluate file (form-where (car body))
                         (lambda () (list (ensure-shape v "lambda-shape"))))
               (loop (cdr body)))))))))

;;; ------------------------------------------------------------------
;;; Reading and evaluating a script

(define (skip-blanks port)
  ;; Skip whitespace and ; comments, so that the port is at the next datum.
  (let ((c (peek-char port)))
    (cond ((eof-object? c) #t)
          ((char-whitespace? c) (read-char port) (skip-blanks port))
          ((char=? c #\;)
           (let loop () (let ((c (read-char port)))
                          (unless (or (eof-object? c) (char=? c #\newline)) (loop))))
           (skip-blanks port))
          (else #t))))

(define (studio-file? file)
  (string-suffix-ci? ".io" file))

(define (run-forms port file module note-where!)
  ;; Read and evaluate every top-level form of PORT in MODULE; return two
  ;; values: a list of (WHERE . VALUES) for the forms, in order, and the
  ;; position of the last form.  NOTE-WHERE! is told the position of each
  ;; form before it is evaluated.
  (let loop ((acc '()) (last-where #f))
    (let* ((where (begin (skip-blanks port)
                         `((line . ,(port-line port)) (column . ,(port-column port)))))
           (form (with-exception-handler
                  (lambda (exn)
                    (scm-error 'mpr-error "load-scheme-shape" "~a"
                               (list (if (read-error? exn)
                                         (exception->string exn)
                                         (string-append file ": " (exception->string exn))))
                               (list 'MPR_ERR_PARSE)))
                  (lambda () (read-script-form port))
                  #:unwind? #t))
           (where (if (pair? (form-where form)) (form-where form) where)))
      (note-where! where)
      (if (eof-object? form)
          (values (reverse acc) last-where)
          (let ((vals (if (big-lambda-shape? form module)
                          (eval-big-lambda-shape file form module)
                          (evaluate file where
                                    (lambda ()
                                      (call-with-values (lambda () (eval form module)) list))))))
            (loop (cons (cons where vals) acc) where))))))

(define* (read-scheme-script port #:key (file (or (port-filename port) "<input>"))
                             (trusted? (script-trusted?)) (module #f)
                             (studio? (studio-file? file))
                             (settings (make-script-settings)))
  "Evaluate the Scheme script read from PORT (named FILE in messages) and
return its script record: every top-level shape (script-shapes), their
union (script-shape) and Studio's settings (script-bounds, ...).  Unless
TRUSTED? (default: the parameter script-trusted?), the script runs in the
sandbox module with the limits script-time-limit, script-allocation-limit
and script-stack-limit.  MODULE, if given, is where it runs instead of a
fresh module (the REPL's, say); STUDIO? marks a Studio script (default: a
.io FILE); SETTINGS is the settings record that set-bounds! and friends
fill (default: a fresh one).  Errors raise an mpr-error whose message reads
FILE:LINE:COL: message."
  (let* ((module (or module (if trusted? (make-script-module) (make-sandbox-script-module))))
         (where #f))
    (unless (module-bound? module '$bracket-list$)
      (module-define! module '$bracket-list$ vec-constructor))
    (define (go)
      (parameterize ((current-script-settings settings)
                     (current-script-variables '()))
        (let-values (((forms last-where)
                      (run-forms port file module (lambda (w) (set! where w)))))
          (list forms last-where (reverse (current-script-variables))))))
    (match (if trusted?
               (go)
               (with-exception-handler
                (lambda (exn)
                  (if (limit-message exn)
                      (script-error file (or where '()) (limit-message exn))
                      (raise-exception exn)))
                (lambda () (call-with-limits go))
                #:unwind? #t))
      ((forms last-where variables)
       (let* ((vals (append-map cdr forms))
              (shapes (filter shape? vals)))
         (unless last-where
           (scm-error 'mpr-error "load-scheme-shape" "~a"
                      (list (string-append file ":1:1: no expression"))
                      (list 'MPR_ERR_PARSE)))
         (make-script file
                      (if (pair? shapes)
                          shapes
                          (match (cdr (last forms))
                            (((? real? v)) (list (ensure-shape v)))
                            (v (script-error file last-where
                                             (format #f "no shape: the last expression gives ~a"
                                                     (match v
                                                       (() "no value")
                                                       ((v) (format #f "~s" v))
                                                       (vs (format #f "the values ~s" vs))))))))
                      vals settings
                      (or studio? (settings-used? settings))
                      variables))))))

(define* (read-scheme-shape port #:optional (file (or (port-filename port) "<input>"))
                            #:key (trusted? (script-trusted?)))
  "Evaluate the Scheme script read from PORT (named FILE in messages) and
return the shape it draws: its one top-level shape or the union of them
(see read-scheme-script)."
  (script-shape (read-scheme-script port #:file file #:trusted? trusted?)))

(define (open-script file who)
  (unless (string? file)
    (scm-error 'wrong-type-arg who
               "Wrong type argument in position 1 (expecting string): ~s"
               (list file) (list file)))
  (let ((port (with-exception-handler
               (lambda (exn)
                 (scm-error 'mpr-error who "~a"
                            (list (string-append file ": " (exception->string exn)))
                            (list 'MPR_ERR_IO)))
               (lambda () (open-input-file file))
               #:unwind? #t)))
    (set-port-filename! port file)
    port))

(define* (load-scheme-script file #:key (trusted? (script-trusted?)) (module #f)
                             (settings (make-script-settings)))
  "Evaluate the Scheme file FILE (a libmpr .scm or a libfive Studio .io
script) and return its script record; see read-scheme-script."
  (let* ((port (open-script file "load-scheme-script"))
         (script (read-scheme-script port #:file file #:trusted? trusted? #:module module
                                     #:settings settings)))
    (close-port port)
    script))

(define* (load-scheme-shape file #:key (trusted? (script-trusted?)))
  "Evaluate the Scheme file FILE (a libmpr .scm or a libfive Studio .io
script) and return the shape it draws: its one top-level shape, or the union
of all of them.  Untrusted unless TRUSTED? (see read-scheme-script)."
  (script-shape (load-scheme-script file #:trusted? trusted?)))
