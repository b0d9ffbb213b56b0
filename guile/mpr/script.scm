;;; (mpr script) -- evaluating .scm model files whose last expression is a
;;; shape.
;;;
;;; A script runs in a fresh module that sees Guile's default bindings,
;;; SRFI-1 and all of (mpr stdlib), so it may use lambda-shape, the standard
;;; library, fold and #[x y z] without importing anything.  Errors are reported as
;;; FILE:LINE:COL: message, pointing at the top-level form (or the binding
;;; of a large lambda-shape, see below) being evaluated when it happened.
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
  #:use-module (srfi srfi-1)
  #:use-module (mpr kernel)
  #:use-module (mpr stdlib)
  #:export (load-scheme-shape
            read-scheme-shape
            make-script-module
            exception->string))

(define (make-script-module)
  "A fresh module with Guile's default bindings, SRFI-1 (list library) and
(mpr stdlib)."
  (let ((m (make-fresh-user-module)))
    (module-use! m (resolve-interface '(srfi srfi-1)))
    (module-use! m (resolve-interface '(mpr stdlib)))
    m))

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

(define (evaluate file where thunk)
  ;; Run THUNK; turn any exception into FILE:LINE:COL: message, at the
  ;; source position WHERE (unless a syntax error names a better one).
  (with-exception-handler
   (lambda (exn)
     (if (mpr-error? exn)
         (script-error file where (mpr-error-message exn))
         (script-error file (or (syntax-error-where exn) where)
                       (exception->string exn))))
   thunk
   #:unwind? #t))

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
     ;; A user module (with a public interface, so that the expander's
     ;; lookups by module name find it without trying to autoload it).
     (let ((child (make-fresh-user-module)))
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
                         (lambda () (ensure-shape v "lambda-shape")))
               (loop (cdr body)))))))))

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

(define* (read-scheme-shape port #:optional (file (or (port-filename port) "<input>")))
  "Evaluate the Scheme code read from PORT (named FILE in messages) in a
fresh script module and return its last value as a shape.  Errors raise an
mpr-error whose message reads FILE:LINE:COL: message."
  (let ((module (make-script-module)))
    (save-module-excursion
     (lambda ()
       (set-current-module module)
       (let loop ((last-where #f) (last-value #f))
         (let* ((where (begin (skip-blanks port)
                              `((line . ,(port-line port)) (column . ,(port-column port)))))
                (form (with-exception-handler
                      (lambda (exn)
                        (scm-error 'mpr-error "load-scheme-shape" "~a"
                                   (list (if (read-error? exn)
                                             (exception->string exn)
                                             (string-append file ": "
                                                            (exception->string exn))))
                                   (list 'MPR_ERR_PARSE)))
                      (lambda () (read port))
                      #:unwind? #t))
                (where (if (pair? (form-where form)) (form-where form) where)))
           (cond
            ((eof-object? form)
             (unless last-where
               (scm-error 'mpr-error "load-scheme-shape" "~a"
                          (list (string-append file ":1:1: no expression"))
                          (list 'MPR_ERR_PARSE)))
             (if (or (shape? last-value) (real? last-value))
                 (ensure-shape last-value)
                 (script-error file last-where
                               (format #f "the last expression is not a shape: ~s"
                                       last-value))))
            ((big-lambda-shape? form module)
             (loop where (eval-big-lambda-shape file form module)))
            (else
             (loop where (evaluate file where (lambda () (eval form module))))))))))))

(define (load-scheme-shape file)
  "Evaluate the Scheme file FILE and return its last expression, a shape.
See read-scheme-shape."
  (unless (string? file)
    (scm-error 'wrong-type-arg "load-scheme-shape"
               "Wrong type argument in position 1 (expecting string): ~s"
               (list file) (list file)))
  (let ((port (with-exception-handler
               (lambda (exn)
                 (scm-error 'mpr-error "load-scheme-shape" "~a"
                            (list (string-append file ": " (exception->string exn)))
                            (list 'MPR_ERR_IO)))
               (lambda () (open-input-file file))
               #:unwind? #t)))
    (set-port-filename! port file)
    (let ((shape (read-scheme-shape port file)))
      (close-port port)
      shape)))
