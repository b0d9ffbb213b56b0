;;; (mpr kernel) -- shapes, their arithmetic, evaluation, text forms and
;;; rendering: the user-facing layer over (mpr ffi).
;;;
;;; A shape is an implicit surface f(x, y, z), negative inside.  It wraps one
;;; reference to a hash-consed libmpr tree; the reference is dropped by a
;;; finalizer when the shape is collected (trees are plain memory).  Numeric
;;; procedures of Guile (+ - * / min max abs sqrt sin ... expt modulo) are
;;; extended with GOOPS methods, so ordinary Scheme arithmetic builds shapes
;;; when any argument is a shape and still computes numbers otherwise.
;;;
;;; Tapes (the compiled form used for evaluation) are cached on the shape and
;;; also freed by a finalizer.  Backends hold device resources, so they are
;;; never freed by a finalizer: open and close them explicitly, or use
;;; call-with-backend.

(define-module (mpr kernel)
  #:use-module (oop goops)
  #:use-module (system foreign)
  #:use-module (rnrs bytevectors)
  #:use-module (srfi srfi-1)
  #:use-module (srfi srfi-9)
  #:use-module (srfi srfi-9 gnu)
  #:use-module (srfi srfi-11)
  #:use-module (ice-9 exceptions)
  #:use-module (ice-9 match)
  #:use-module (ice-9 control)
  #:use-module (mpr ffi)
  #:use-module (mpr vec)
  #:export (<shape> shape? ensure-shape number->shape
            shape-x shape-y shape-z make-shape
            square
            lambda-shape define-shape remap-shape shape-remap
            shape-op shape-value shape-children shape-size shape-equal?
            shape-constant? shape-id shape-clause-count shape-variables
            shape-eval shape-derivs shape-eval-derivs
            shape->string string->shape load-shape save-shape
            ;; libfive's names
            shape-save shape-load shape-tree-id
            make-var var? constant free-variables-supported?
            shape-bind shape-var-value
            nth-root compare sign nan-fill
            sequence values-from values->list
            op-available?
            ;; errors
            mpr-error? mpr-error-status mpr-error-message
            ;; backends
            <backend> backend? open-backend close-backend call-with-backend
            backend-open? backend-name backend-device
            backend-available? backend-list
            ;; images
            <image> image? make-image image-width image-height image-format
            image-stride image-bytevector image-ref image-coverage
            image-write-png
            ;; rendering
            render-2d render-3d
            mpr-library-version))

;;; ------------------------------------------------------------------
;;; Errors

(define (status-symbol st)
  (string->symbol (pointer->string (mpr-status-name st))))

(define (library-message)
  (pointer->string (mpr-errmsg)))

(define (raise-mpr-error who status message)
  "Raise an exception of kind mpr-error: the message is libmpr's, the
status symbol (MPR_ERR_...) is the one datum of its rest list."
  (scm-error 'mpr-error who "~a"
             (list (if (string-null? message)
                       (pointer->string (mpr-status-str status))
                       message))
             (list (status-symbol status))))

(define (check-status st who)
  (unless (= st MPR_OK)
    (raise-mpr-error who st (library-message))))

(define (bad-arg who pos obj expecting)
  (scm-error 'wrong-type-arg who
             "Wrong type argument in position ~a (expecting ~a): ~s"
             (list pos expecting obj) (list obj)))

(define (mpr-error? exn)
  "True if the exception EXN was raised by libmpr (its kind is mpr-error)."
  (eq? (exception-kind exn) 'mpr-error))

(define (mpr-error-status exn)
  "The status of the mpr-error EXN, a symbol such as MPR_ERR_PARSE."
  (match (exception-args exn)
    ((who fmt args (status . _)) status)
    (_ #f)))

(define (mpr-error-message exn)
  "The message libmpr gave for the mpr-error EXN."
  (match (exception-args exn)
    ((who fmt (msg . _) . _) msg)
    (_ #f)))

(define (mpr-library-version)
  "The version string of the libmpr shared library in use."
  (pointer->string (mpr-version)))

;;; ------------------------------------------------------------------
;;; Opcodes.  Numbers are fixed forever by mpr.h.

(define OP_CONST 1) (define OP_VAR_X 2) (define OP_VAR_Y 3) (define OP_VAR_Z 4)
(define OP_NEG 10) (define OP_ABS 11) (define OP_SQUARE 12) (define OP_SQRT 13)
(define OP_SIN 14) (define OP_COS 15) (define OP_TAN 16) (define OP_ASIN 17)
(define OP_ACOS 18) (define OP_ATAN 19) (define OP_EXP 20) (define OP_LOG 21)
(define OP_ADD 40) (define OP_SUB 41) (define OP_MUL 42) (define OP_DIV 43)
(define OP_MIN 44) (define OP_MAX 45) (define OP_ATAN2 46) (define OP_POW 47)
(define OP_MOD 48)

;; Vector of (sexp-name vm-name arity) per opcode number, or #f; read from
;; the library on first use.
(define %op-table #f)
(define (op-table)
  (or %op-table
      (let ((v (make-vector MPR_OP__MAX #f)))
        (do ((i 0 (+ i 1))) ((= i MPR_OP__MAX))
          (let ((arity (mpr-op-arity i)))
            (when (>= arity 0)
              (vector-set! v i (list (string->symbol (pointer->string (mpr-op-name i)))
                                     (string->symbol (pointer->string (mpr-op-vm-name i)))
                                     arity)))))
        (set! %op-table v)
        v)))

(define (op-info op) (vector-ref (op-table) op))

(define (symbol->op sym)
  (let ((t (op-table)))
    (let loop ((i 0))
      (cond ((= i MPR_OP__MAX) #f)
            ((and (vector-ref t i)
                  (or (eq? sym (car (vector-ref t i)))
                      (eq? sym (cadr (vector-ref t i)))))
             i)
            (else (loop (+ i 1)))))))

;;; ------------------------------------------------------------------
;;; The shape type

(define-class <shape> ()
  (ptr #:init-keyword #:ptr)          ; pointer, finalized by mpr_tree_unref
  (tape #:init-value #f))             ; cached compiled tape, or #f

(define (shape? x)
  "True if X is a shape."
  (is-a? x <shape>))

(define (shape-ptr s) (slot-ref s 'ptr))

(define %tree-finalizer #f)
(define (tree-finalizer)
  (or %tree-finalizer
      (begin (set! %tree-finalizer (mpr-tree-unref-pointer)) %tree-finalizer)))

(define (wrap-tree p who)
  ;; P holds one reference, which the new shape takes over.
  (if (null-pointer? p)
      (raise-mpr-error who MPR_ERR_NOMEM (library-message))
      (make <shape> #:ptr (make-pointer (pointer-address p) (tree-finalizer)))))

(define (ref s)
  ;; A new reference to the tree of the shape S, for a consuming call.
  (mpr-tree-ref (shape-ptr s)))

(define (call-with-tree s proc)
  ;; Calls PROC with the tree of the shape S, held by a reference of its
  ;; own until PROC returns: a walk over the tree's raw pointers must not
  ;; outlive the tree if S is collected meanwhile (its finalizer unrefs).
  (let ((p (ref s)))
    (dynamic-wind (lambda () #f) (lambda () (proc p)) (lambda () (mpr-tree-unref p)))))

(define (number->shape n)
  "The constant shape of the real number N, kept in double precision (the
f64 mode uses it as it is, the f32 modes rounded to single precision)."
  (unless (real? n) (bad-arg "number->shape" 1 n "real number"))
  (wrap-tree (mpr-tree-const-d (exact->inexact n)) "number->shape"))

(define* (ensure-shape x #:optional (who "ensure-shape") (pos 1))
  "Return X if it is a shape, its constant shape if it is a real number;
raise wrong-type-arg otherwise."
  (cond ((shape? x) x)
        ((real? x) (number->shape x))
        (else (bad-arg who pos x "shape or real number"))))

(define-syntax-rule (define-cached name doc expr)
  (define name
    (let ((v #f))
      (lambda () doc (or v (begin (set! v expr) v))))))

(define-cached shape-x "The shape of the x coordinate (what lambda-shape binds x to)."
  (wrap-tree (mpr-tree-x) "shape-x"))
(define-cached shape-y "The shape of the y coordinate (what lambda-shape binds y to)."
  (wrap-tree (mpr-tree-y) "shape-y"))
(define-cached shape-z "The shape of the z coordinate (what lambda-shape binds z to)."
  (wrap-tree (mpr-tree-z) "shape-z"))

(define (unary op a who)
  (wrap-tree (mpr-tree-unary op (ref a)) who))

(define (binary op a b who)
  (wrap-tree (mpr-tree-binary op (ref a) (ref b)) who))

(define (make-shape op . args)
  "Build a shape from an opcode name and one or two arguments, which may be
shapes or numbers: the S-expression name (+ sqrt atan2 ...), the .vm name
(add ln ...) or libfive's name (recip nth-root nanfill const-var var-free
...).  (make-shape 'x) is the X coordinate, and so on."
  (match (cons op args)
    (('recip a) (/ 1 (ensure-shape a "make-shape" 2)))
    (('constant v) (number->shape v))
    (('var-free) (make-var))
    (('const-var a) (constant a))
    (('nth-root a b) (nth-root (ensure-shape a "make-shape" 2) (inexact->exact b)))
    (('nanfill a b) (nan-fill a b))
    (('compare a b) (compare a b))
    (_
     (let ((n (and (symbol? op) (symbol->op op))))
       (unless n (bad-arg "make-shape" 1 op "opcode name"))
       (match (cons (caddr (op-info n)) args)
         ((0) (cond ((= n OP_VAR_X) (shape-x)) ((= n OP_VAR_Y) (shape-y))
                    ((= n OP_VAR_Z) (shape-z))
                    ((eqv? n (find-op '(var var-free))) (make-var))
                    (else (bad-arg "make-shape" 1 op "opcode other than const"))))
         ((0 v) (if (= n OP_CONST) (number->shape v)
                    (scm-error 'wrong-number-of-args "make-shape"
                               "Opcode ~s takes no argument" (list op) #f)))
         ((1 a) (unary n (ensure-shape a "make-shape" 2) "make-shape"))
         ((2 a b) (binary n (ensure-shape a "make-shape" 2)
                          (ensure-shape b "make-shape" 3) "make-shape"))
         (_ (scm-error 'wrong-number-of-args "make-shape"
                       "Wrong number of arguments for opcode ~s" (list op) #f)))))))

;;; ------------------------------------------------------------------
;;; Arithmetic.  The numeric procedures are primitive generics: numbers take
;;; the fast path and never reach these methods.

(define-generic square)
(define-method (square (a <number>)) (* a a))

;; For every extended procedure, arguments that are neither numbers nor
;; shapes raise wrong-type-arg (GOOPS would otherwise report a goops-error).
(define (first-bad-arg who args)
  (let loop ((args args) (i 1))
    (cond ((null? args) (bad-arg who 1 #f "shape or real number"))
          ((or (shape? (car args)) (real? (car args))) (loop (cdr args) (+ i 1)))
          (else (bad-arg who i (car args) "shape or real number")))))

(define-syntax-rule (define-shape-binary generic op name)
  (begin
    (define-method (generic (a <shape>) (b <shape>)) (binary op a b name))
    (define-method (generic (a <shape>) (b <real>)) (binary op a (number->shape b) name))
    (define-method (generic (a <real>) (b <shape>)) (binary op (number->shape a) b name))
    (define-method (generic (a <top>) (b <top>)) (first-bad-arg name (list a b)))))

(define-syntax-rule (define-shape-unary generic op name)
  (begin
    (define-method (generic (a <shape>)) (unary op a name))
    (define-method (generic (a <top>)) (first-bad-arg name (list a)))))

(define-shape-binary + OP_ADD "+")
(define-shape-binary - OP_SUB "-")
;; Guile's compiler turns (- a) into (- 0 a); keep that a negation, so that
;; compiled and interpreted code build the same tree.
(define-method (- (a <integer>) (b <shape>))
  (if (eqv? a 0) (unary OP_NEG b "-") (binary OP_SUB (number->shape a) b "-")))
(define-shape-binary * OP_MUL "*")
(define-shape-binary / OP_DIV "/")
(define-shape-binary min OP_MIN "min")
(define-shape-binary max OP_MAX "max")
(define-shape-binary atan OP_ATAN2 "atan")
(define-shape-binary modulo OP_MOD "modulo")

(define-shape-unary - OP_NEG "-")
(define-shape-unary abs OP_ABS "abs")
(define-shape-unary square OP_SQUARE "square")
(define-shape-unary sqrt OP_SQRT "sqrt")
(define-shape-unary sin OP_SIN "sin")
(define-shape-unary cos OP_COS "cos")
(define-shape-unary tan OP_TAN "tan")
(define-shape-unary asin OP_ASIN "asin")
(define-shape-unary acos OP_ACOS "acos")
(define-shape-unary atan OP_ATAN "atan")
(define-shape-unary exp OP_EXP "exp")
(define-shape-unary log OP_LOG "log")

(define-method (/ (a <shape>)) (binary OP_DIV (number->shape 1) a "/"))
(define-method (/ (a <top>)) (first-bad-arg "/" (list a)))
(define-method (+ (a <shape>)) a)
(define-method (+ (a <top>)) (first-bad-arg "+" (list a)))
(define-method (* (a <shape>)) a)
(define-method (* (a <top>)) (first-bad-arg "*" (list a)))
(define-method (min (a <shape>)) a)
(define-method (max (a <shape>)) a)

;; expt: libfive's rules.  A shape to an integer power is a square (2),
;; itself (1), or C's powf, which takes a negative base to an integer power;
;; to a fraction p/q it is the real q-th root of the p-th power, as in
;; libfive (odd roots of negative numbers are negative, even ones NaN); to
;; any other real power it is powf (NaN for a negative base).
(define-method (expt (a <shape>) (b <real>))
  (cond ((eqv? b 2) (unary OP_SQUARE a "expt"))
        ((eqv? b 1) a)
        ((and (exact? b) (not (integer? b)))
         (nth-root (expt a (numerator b)) (denominator b)))
        (else (binary OP_POW a (number->shape b) "expt"))))
(define-method (expt (a <shape>) (b <shape>)) (binary OP_POW a b "expt"))
(define-method (expt (a <real>) (b <shape>)) (binary OP_POW (number->shape a) b "expt"))
(define-method (expt (a <top>) (b <top>)) (first-bad-arg "expt" (list a b)))

;;; ------------------------------------------------------------------
;;; Operations that newer versions of libmpr may add to their opcode table.
;;; Each is looked up by name in the library's table (mpr_op_name or
;;; mpr_op_vm_name) the first time it is used: where the library has it,
;;; the shape uses the opcode; where not, the procedures below fall back on
;;; an equivalent built from the ops every libmpr has, or raise an
;;; mpr-error with status MPR_ERR_UNSUPPORTED naming what is missing.

(define (find-op names)
  ;; The opcode number of the first of NAMES the library knows, or #f.
  (any symbol->op names))

(define (op-available? name)
  "True if the libmpr in use has an opcode named NAME (a symbol: its
S-expression name such as atan2, or its .vm name such as ln)."
  (and (symbol? name) (symbol->op name) #t))

(define (unsupported who what)
  ;; WHAT names the missing feature: "the floor opcode", ...
  (raise-mpr-error who MPR_ERR_UNSUPPORTED
                   (string-append who ": this libmpr has no " what)))

(define (apply-op n args who)
  (match args
    ((a) (unary n (ensure-shape a who 1) who))
    ((a b) (binary n (ensure-shape a who 1) (ensure-shape b who 2) who))))

(define (signum-shape d)
  ;; -1, 0 or 1 by the sign of D without a sign opcode: D scaled by 2^254
  ;; (in two steps, so that even the smallest subnormal reaches 1) and
  ;; clamped to [-1, 1].  Exact except that a NaN gives 1 (min and max
  ;; ignore NaN).  Built from sound ops, so its intervals are sound.
  (let ((k (number->shape (expt 2. 127))))
    (max -1 (min 1 (* (* d k) k)))))

(define (sign x)
  "The sign of X, -1, 0 or 1: a number for a number; for a shape, the sign
opcode of libmpr, or where the library has none an equivalent of min, max
and products (which gives 1 where X is NaN)."
  (cond ((real? x) (cond ((> x 0) 1) ((< x 0) -1) (else 0)))
        ((shape? x) (let ((n (find-op '(sign))))
                      (if n (apply-op n (list x) "sign") (signum-shape x))))
        (else (bad-arg "sign" 1 x "shape or real number"))))

(define (compare a b)
  "libfive's compare: -1 where A < B, 1 where A > B, 0 where they are equal.
For shapes, the compare opcode of libmpr, else the sign of A - B (see sign)."
  (cond ((and (real? a) (real? b)) (cond ((< a b) -1) ((> a b) 1) (else 0)))
        ((or (shape? a) (shape? b))
         (let ((n (find-op '(compare))))
           (if n
               (apply-op n (list a b) "compare")
               (sign (- (ensure-shape a "compare" 1) (ensure-shape b "compare" 2))))))
        (else (first-bad-arg "compare" (list a b)))))

(define (nan-fill a b)
  "libfive's nan-fill: A, or B where A is NaN.  For shapes it needs the
nan-fill opcode of libmpr (an mpr-error MPR_ERR_UNSUPPORTED otherwise)."
  (cond ((and (real? a) (real? b)) (if (nan? a) b a))
        ((or (shape? a) (shape? b))
         (let ((n (find-op '(nan-fill nanfill))))
           (if n (apply-op n (list a b) "nan-fill") (unsupported "nan-fill" "nan-fill opcode"))))
        (else (first-bad-arg "nan-fill" (list a b)))))

(define (nth-root a n)
  "The real N-th root of A, N a positive integer, as libfive takes it: an
odd root of a negative number is negative, an even one NaN.  For a shape,
the nth-root opcode of libmpr, else sqrt for N = 2, powf for other even N
and (sign A) |A|^(1/N) for odd N."
  (unless (and (exact-integer? n) (> n 0)) (bad-arg "nth-root" 2 n "positive integer"))
  (cond ((real? a)
         (cond ((= n 1) a)
               ((and (< a 0) (even? n)) +nan.0)
               ((< a 0) (- (expt (- a) (/ 1. n))))
               (else (expt a (/ 1. n)))))
        ((shape? a)
         (let ((op (find-op '(nth-root))))
           (cond ((= n 1) a)
                 (op (binary op a (number->shape n) "nth-root"))
                 ((= n 2) (unary OP_SQRT a "nth-root"))
                 ((even? n) (binary OP_POW a (number->shape (/ 1. n)) "nth-root"))
                 (else (* (sign a) (binary OP_POW (abs a) (number->shape (/ 1. n))
                                           "nth-root"))))))
        (else (bad-arg "nth-root" 1 a "shape or real number"))))

;; Rounding: Guile's floor, ceiling, round and truncate take shapes where the
;; library has the opcodes.
(define-syntax-rule (define-rounding generic names what)
  (define-method (generic (a <shape>))
    (let ((n (find-op 'names)))
      (if n (unary n a what) (unsupported what (string-append what " opcode"))))))
(define-rounding floor (floor) "floor")
(define-rounding ceiling (ceil ceiling) "ceil")
(define-rounding round (round) "round")
(define-rounding truncate (trunc truncate) "trunc")

;;; ------------------------------------------------------------------
;;; Free variables (libfive's make-var, var?, constant).
;;;
;;; HOOK: a free variable is a leaf whose value is given at evaluation
;;; time, so that a tape re-renders with new values without recompiling.
;;; The kernel uses them as soon as libmpr exports mpr_tree_var_named
;;; (`mpr_tree *mpr_tree_var_named(const char *name, double value)`, a new
;;; variable each call, with a default value) and has an opcode named var;
;;; until then make-var raises MPR_ERR_UNSUPPORTED and scripts read
;;; Studio's #N literals as constants (see (mpr script)).

(define %var-constructor 'unknown)
(define (var-constructor)
  (when (eq? %var-constructor 'unknown)
    (set! %var-constructor
      (and (libmpr-has-symbol? "mpr_tree_var_named") (find-op '(var var-free))
           (pointer->procedure '* (libmpr-pointer "mpr_tree_var_named") (list '* double)))))
  %var-constructor)

(define (free-variables-supported?)
  "True if the libmpr in use has free variables (make-var works)."
  (and (var-constructor) #t))

(define* (make-var #:optional (value 0))
  "A new free variable: a shape whose value is set when the shape is
evaluated, not when it is built; VALUE (default 0) is its value until a
compiled tape is bound to another.  Needs a libmpr with free variables (see
free-variables-supported?); raises an mpr-error MPR_ERR_UNSUPPORTED
otherwise."
  (unless (real? value) (bad-arg "make-var" 1 value "real number"))
  (let ((make (var-constructor)))
    (if make
        (wrap-tree (make %null-pointer (exact->inexact value)) "make-var")
        (unsupported "make-var" "free variables (mpr_tree_var_named)"))))

(define (var? s)
  "True if S is a free variable (made by make-var)."
  (and (shape? s)
       (let ((n (find-op '(var var-free))))
         (and n (= (mpr-tree-op (shape-ptr s)) n)))))

(define (constant s)
  "The shape S with its free variables locked, as in libfive: the same
values, but derivatives with respect to the variables are zero.  Uses the
const-var opcode where libmpr has one; a shape without free variables is
returned as it is."
  (let ((s (ensure-shape s "constant"))
        (n (find-op '(const-var))))
    (if n (unary n s "constant") s)))

;;; ------------------------------------------------------------------
;;; libfive's macros for chains of operations and multiple values.

(define-syntax-rule (values->list expr ...)
  "(values->list expr ...)
All the values of every EXPR, in order, as one list (libfive's)."
  (append (call-with-values (lambda () expr) list) ...))

(define-syntax-rule (values-from expr ...)
  "(values-from expr ...)
All the values of every EXPR, returned as multiple values (libfive's)."
  (apply values (values->list expr ...)))

(define-syntax thread-steps
  (syntax-rules ()
    ((_ v) v)
    ((_ v (f arg ...) step ...) (thread-steps (f v arg ...) step ...))
    ((_ v f step ...) (thread-steps (f v) step ...))))

(define-syntax-rule (sequence first step ...)
  "(sequence shape (f a ...) (g b ...) ...)
libfive's chain of operations: (g (f SHAPE a ...) b ...), each step getting
the result of the one before as its first argument.  When SHAPE returns
several values, each goes through the steps and sequence returns all the
results as multiple values."
  (apply values (map (lambda (v) (thread-steps v step ...)) (values->list first))))

;;; ------------------------------------------------------------------
;;; Inspection

(define (shape-op s)
  "The operation at the root of the shape S as a symbol: const, x, y, z, or
an S-expression operator name such as + max sqrt atan2."
  (car (op-info (mpr-tree-op (shape-ptr (ensure-shape s "shape-op"))))))

(define (shape-value s)
  "The value of the constant shape S (a number), or #f if S is not constant."
  (let ((s (ensure-shape s "shape-value")))
    (and (= (mpr-tree-op (shape-ptr s)) OP_CONST)
         (mpr-tree-value (shape-ptr s)))))

(define (shape-constant? s)
  "True if the shape S is a constant."
  (= (mpr-tree-op (shape-ptr (ensure-shape s "shape-constant?"))) OP_CONST))

(define (borrowed->shape p)
  (wrap-tree (mpr-tree-ref p) "shape-children"))

(define (shape-children s)
  "The operands of the root operation of the shape S, as a list of zero,
one or two shapes."
  (call-with-tree (ensure-shape s "shape-children")
    (lambda (p)
      (let ((a (mpr-tree-lhs p)) (b (mpr-tree-rhs p)))
        (cond ((null-pointer? a) '())
              ((null-pointer? b) (list (borrowed->shape a)))
              (else (list (borrowed->shape a) (borrowed->shape b))))))))

(define (shape-size s)
  "The number of distinct nodes of the shape S (constants and coordinates
included)."
  (mpr-tree-size (shape-ptr (ensure-shape s "shape-size"))))

(define (shape-id s)
  "An integer naming the node of the shape S: trees are hash-consed, so two
shapes built the same way have the same id while both are alive."
  (pointer-address (shape-ptr (ensure-shape s "shape-id"))))

(define (shape-equal? a b)
  "True if the shapes A and B are the same expression (the same node)."
  (= (shape-id a) (shape-id b)))

(define-method (equal? (a <shape>) (b <shape>)) (shape-equal? a b))

(define (shape-variables s)
  "The coordinates the shape S depends on: a sublist of (x y z)."
  (let ((seen (make-hash-table)) (found '()))
    (call-with-tree (ensure-shape s "shape-variables")
      (lambda (root)
        (let loop ((stack (list root)))
          (unless (null? stack)
            (let* ((p (car stack)) (addr (pointer-address p)))
              (if (hashv-ref seen addr)
                  (loop (cdr stack))
                  (let ((op (mpr-tree-op p)))
                    (hashv-set! seen addr #t)
                    (cond ((= op OP_VAR_X) (set! found (cons 'x found)))
                          ((= op OP_VAR_Y) (set! found (cons 'y found)))
                          ((= op OP_VAR_Z) (set! found (cons 'z found))))
                    (let ((a (mpr-tree-lhs p)) (b (mpr-tree-rhs p)))
                      (loop (append (if (null-pointer? a) '() (list a))
                                    (if (null-pointer? b) '() (list b))
                                    (cdr stack)))))))))))
    (filter (lambda (v) (memq v found)) '(x y z))))

;; The shortest decimal that reads back as the same single float.
(define (f32 x)
  (let ((bv (make-bytevector 4)))
    (bytevector-ieee-single-native-set! bv 0 x)
    (bytevector-ieee-single-native-ref bv 0)))

(define (float->string v)
  (cond ((nan? v) "+nan.0")
        ((inf? v) (if (> v 0) "+inf.0" "-inf.0"))
        ((and (integer? v) (< (abs v) 1e7))
         (number->string (inexact->exact v)))
        (else
         (let* ((e (inexact->exact (floor (/ (log (abs v)) (log 10)))))
                (exact (inexact->exact v)))
           (let loop ((k 1))
             (let* ((q (expt 10 (- e k -1)))
                    (d (exact->inexact (* (round (/ exact q)) q))))
               (if (or (>= k 9) (= (f32 d) (f32 v)))
                   (number->string d)
                   (loop (+ k 1)))))))))

(define (shape-preview s limit)
  ;; The S-expression of S, cut off after about LIMIT characters.
  (let ((port (open-output-string)) (count 0))
    (define (put str)
      (set! count (+ count (string-length str)))
      (display str port))
    (call-with-tree s
      (lambda (root)
        (let/ec done
          (let walk ((p root))
            (when (> count limit) (put " ...") (done #f))
            (let ((op (mpr-tree-op p)))
              (cond ((= op OP_CONST) (put (float->string (mpr-tree-value p))))
                    ((= op OP_VAR_X) (put "x"))
                    ((= op OP_VAR_Y) (put "y"))
                    ((= op OP_VAR_Z) (put "z"))
                    (else
                     (put "(") (put (symbol->string (car (op-info op))))
                     (put " ") (walk (mpr-tree-lhs p))
                     (let ((b (mpr-tree-rhs p)))
                       (unless (null-pointer? b) (put " ") (walk b)))
                     (put ")"))))))))
    (get-output-string port)))

(define-method (write (s <shape>) port)
  (format port "#<shape ~a>" (shape-preview s 60)))

;;; ------------------------------------------------------------------
;;; Building shapes from Scheme code

(define-syntax lambda-shape
  (syntax-rules ()
    "(lambda-shape (x y z) body ...)
Run BODY once, with x, y and z bound to the coordinate shapes, and return
the shape it computes (a number becomes a constant shape).  (lambda-shape
(x y) ...) binds only x and y, (lambda-shape (x) ...) only x."
    ((_ (a) body ...)
     (finish-lambda-shape ((lambda (a) body ...) (shape-x))))
    ((_ (a b) body ...)
     (finish-lambda-shape ((lambda (a b) body ...) (shape-x) (shape-y))))
    ((_ (a b c) body ...)
     (finish-lambda-shape ((lambda (a b c) body ...) (shape-x) (shape-y) (shape-z))))
    ((_ formals body ...)
     (finish-lambda-shape (apply (lambda formals body ...)
                                 (list (shape-x) (shape-y) (shape-z)))))))

(define (finish-lambda-shape v)
  (ensure-shape v "lambda-shape"))

(define-syntax-rule (define-shape (name . formals) body ...)
  "(define-shape (name x y z) body ...)
Define NAME as the shape (lambda-shape (x y z) body ...)."
  (define name (lambda-shape formals body ...)))

(define-syntax remap-shape
  (syntax-rules ()
    "(remap-shape (shape x y z) x* y* z*)
SHAPE with its coordinates replaced by the expressions X*, Y* and Z* of x,
y and z: its value at p is SHAPE's at (x*(p), y*(p), z*(p)).  libfive's
order, (remap-shape shape (x y z) x* y* z*), works too."
    ((_ (shape . formals) x* y* z*)
     (remap-shape shape formals x* y* z*))
    ((_ shape formals x* y* z*)
     (shape-remap shape
                  (lambda-shape formals x*)
                  (lambda-shape formals y*)
                  (lambda-shape formals z*)))))

(define (shape-remap s x* y* z*)
  "The shape S with its coordinates x, y and z replaced by the shapes (or
numbers) X*, Y* and Z*: f(x*(p), y*(p), z*(p)).  The tree is rebuilt
bottom-up with an explicit stack, each shared node once, so deep trees need
no deep recursion."
  (let* ((s (ensure-shape s "shape-remap" 1))
         (x* (ensure-shape x* "shape-remap" 2))
         (y* (ensure-shape y* "shape-remap" 3))
         (z* (ensure-shape z* "shape-remap" 4)))
    (if (and (shape-equal? x* (shape-x)) (shape-equal? y* (shape-y))
             (shape-equal? z* (shape-z)))
        s
        (remap-tree s x* y* z*))))

(define (remap-tree s x* y* z*)
  ;; memo: node address -> pointer holding one reference to the new node.
  (let ((memo (make-hash-table))
        (root (shape-ptr s))
        (xp (shape-ptr x*)) (yp (shape-ptr y*)) (zp (shape-ptr z*)))
    (define (done? p) (hashv-ref memo (pointer-address p)))
    (define (release-all)
      (hash-for-each (lambda (k v) (mpr-tree-unref v)) memo))
    (let loop ((stack (list root)))
      (unless (null? stack)
        (let* ((p (car stack)) (addr (pointer-address p)))
          (if (hashv-ref memo addr)
              (loop (cdr stack))
              (let ((op (mpr-tree-op p)))
                (cond
                 ((= op OP_VAR_X) (hashv-set! memo addr (mpr-tree-ref xp)) (loop (cdr stack)))
                 ((= op OP_VAR_Y) (hashv-set! memo addr (mpr-tree-ref yp)) (loop (cdr stack)))
                 ((= op OP_VAR_Z) (hashv-set! memo addr (mpr-tree-ref zp)) (loop (cdr stack)))
                 ;; constants and free variables (leaves) stay themselves
                 ((or (= op OP_CONST) (= (mpr-op-arity op) 0))
                  (hashv-set! memo addr (mpr-tree-ref p)) (loop (cdr stack)))
                 (else
                  (let* ((a (mpr-tree-lhs p))
                         (b (mpr-tree-rhs p))
                         (unary? (null-pointer? b))
                         (need (filter (lambda (c) (not (done? c)))
                                       (if unary? (list a) (list b a)))))
                    (if (pair? need)
                        (loop (append need stack))
                        (let ((new (if unary?
                                       (mpr-tree-unary op (mpr-tree-ref (done? a)))
                                       (mpr-tree-binary op (mpr-tree-ref (done? a))
                                                        (mpr-tree-ref (done? b))))))
                          (when (null-pointer? new)
                            (let ((msg (library-message)))
                              (release-all)
                              (raise-mpr-error "shape-remap" MPR_ERR_NOMEM msg)))
                          (hashv-set! memo addr new)
                          (loop (cdr stack))))))))))))
    (let ((result (mpr-tree-ref (done? root))))
      (release-all)
      (wrap-tree result "shape-remap"))))

;;; ------------------------------------------------------------------
;;; Evaluation

(define %tape-finalizer #f)
(define (tape-finalizer)
  (or %tape-finalizer
      (begin (set! %tape-finalizer (mpr-tape-free-pointer)) %tape-finalizer)))

(define (out-pointer) (make-bytevector (sizeof '*) 0))
(define (out-pointer-ref bv) (make-pointer (bytevector-uint-ref bv 0 (native-endianness) (sizeof '*))))

;; Tapes live in C memory the collector does not see, so many large ones
;; could pile up between collections; after every few million compiled
;; clauses the collector is run, which finalizes the unreachable ones.
(define %clauses-since-gc 0)
(define %clauses-per-gc 4000000)

(define (shape-tape s who)
  ;; The compiled tape of S (a pointer finalized by mpr_tape_free), cached.
  (or (slot-ref s 'tape)
      (let* ((out (out-pointer))
             (st (mpr-tape-compile (shape-ptr s) (bytevector->pointer out))))
        (check-status st who)
        (let ((tape (make-pointer (pointer-address (out-pointer-ref out))
                                  (tape-finalizer))))
          (slot-set! s 'tape tape)
          (set! %clauses-since-gc (+ %clauses-since-gc (mpr-tape-clause-count tape)))
          (when (> %clauses-since-gc %clauses-per-gc)
            (set! %clauses-since-gc 0)
            (gc))
          tape))))

;; Binding variables: a tape's variables have values (mpr_tape_bind makes a
;; new tape sharing the compiled clauses), so a shape is re-rendered with
;; other values without compiling it again.

(define (var-index tape v who)
  ;; The tape's number for the variable V, or #f if the tape does not use it.
  (let* ((out (make-bytevector (sizeof size_t) 0))
         (st (mpr-tape-var-find tape (shape-ptr v) (bytevector->pointer out))))
    (and (= st MPR_OK)
         (bytevector-uint-ref out 0 (native-endianness) (sizeof size_t)))))

(define (check-bindings bindings who)
  (unless (list? bindings) (bad-arg who 2 bindings "list of (variable . value) pairs"))
  (for-each (lambda (b)
              (unless (and (pair? b) (var? (car b)) (real? (cdr b)))
                (bad-arg who 2 b "(variable . real value) pair")))
            bindings))

(define (shape-bind s bindings)
  "A shape equal to S whose free variables take the values of BINDINGS,
an alist of (VARIABLE . VALUE) pairs, e.g. (shape-bind s `((,r . 0.4))).
Variables S does not use are ignored; those not named keep the values they
have in S (their defaults, or an earlier shape-bind's).  S's compiled tape
is shared, not compiled again: binding costs a copy of its constant table,
so a shape can be re-rendered with new values at once.  The values belong
to the returned shape only: a shape built from it (a union, a transform)
is a new tree and starts again from the variables' defaults, so bind last."
  (let ((s (ensure-shape s "shape-bind")))
    (check-bindings bindings "shape-bind")
    (let* ((tape (shape-tape s "shape-bind"))
           (n (mpr-tape-var-count tape))
           (vals (make-bytevector (* 8 (max n 1)) 0)))
      (do ((i 0 (+ i 1))) ((= i n))
        (bytevector-ieee-double-native-set! vals (* 8 i) (mpr-tape-var-value tape i)))
      (for-each (lambda (b)
                  (let ((i (var-index tape (car b) "shape-bind")))
                    (when i
                      (bytevector-ieee-double-native-set!
                       vals (* 8 i) (exact->inexact (cdr b))))))
                bindings)
      (let* ((out (out-pointer))
             (st (mpr-tape-bind tape (bytevector->pointer vals) n
                                (bytevector->pointer out))))
        (check-status st "shape-bind")
        (let ((bound (make <shape> #:ptr (make-pointer (pointer-address (ref s))
                                                       (tree-finalizer)))))
          (slot-set! bound 'tape (make-pointer (pointer-address (out-pointer-ref out))
                                               (tape-finalizer)))
          bound)))))

(define (shape-var-value s v)
  "The value the free variable V has in the shape S (its default unless S
comes from shape-bind), or #f if S does not use V."
  (let ((s (ensure-shape s "shape-var-value")))
    (unless (var? v) (bad-arg "shape-var-value" 2 v "free variable"))
    (let* ((tape (shape-tape s "shape-var-value"))
           (i (var-index tape v "shape-var-value")))
      (and i (mpr-tape-var-value tape i)))))

(define (shape-clause-count s)
  "The number of clauses (operations) of the compiled tape of the shape S."
  (let ((s (ensure-shape s "shape-clause-count")))
    (mpr-tape-clause-count (shape-tape s "shape-clause-count"))))

(define (coordinate v who pos)
  (unless (real? v) (bad-arg who pos v "real number"))
  (exact->inexact v))

(define (point->xyz p who pos)
  (match (vec->list (->vec3 p who))
    ((x y z) (values (coordinate x who pos) (coordinate y who pos)
                     (coordinate z who pos)))))

(define (eval-interval s lower upper)
  (let-values (((x0 y0 z0) (point->xyz lower "shape-eval" 2))
               ((x1 y1 z1) (point->xyz upper "shape-eval" 3)))
    (let* ((tape (shape-tape s "shape-eval"))
           (iv (lambda (a b) (make-c-struct %mpr-interval-type (list a b))))
           (r (mpr-tape-eval-interval tape (iv x0 x1) (iv y0 y1) (iv z0 z1))))
      (match (parse-c-struct r %mpr-interval-type)
        ((lo hi) (cons lo hi))))))

(define shape-eval
  (case-lambda
    "(shape-eval SHAPE POINT) is the value of SHAPE at POINT (a vec2, vec3
or list of coordinates), as is (shape-eval SHAPE X Y Z).
(shape-eval SHAPE LOWER UPPER) is an interval (LO . HI) that contains the
value of SHAPE everywhere in the box between the corners LOWER and UPPER;
it is (-inf.0 . +inf.0) where the value may be NaN."
    ((s p)
     (let ((s (ensure-shape s "shape-eval")))
       (let-values (((x y z) (point->xyz p "shape-eval" 2)))
         (mpr-tape-eval (shape-tape s "shape-eval") x y z))))
    ((s lower upper)
     (eval-interval (ensure-shape s "shape-eval") lower upper))
    ((s x y z)
     (let ((s (ensure-shape s "shape-eval")))
       (mpr-tape-eval (shape-tape s "shape-eval")
                      (coordinate x "shape-eval" 2) (coordinate y "shape-eval" 3)
                      (coordinate z "shape-eval" 4))))))

(define (shape-eval-derivs s p)
  "Two values: the value of the shape S at the point P and its gradient
there, a vec3 (df/dx df/dy df/dz), by forward-mode differentiation."
  (let ((s (ensure-shape s "shape-eval-derivs")))
    (let-values (((x y z) (point->xyz p "shape-eval-derivs" 2)))
      (let* ((out (make-bytevector 16 0))
             (st (mpr-tape-eval-deriv (shape-tape s "shape-eval-derivs") x y z
                                      (bytevector->pointer out))))
        (check-status st "shape-eval-derivs")
        (let ((f (lambda (i) (bytevector-ieee-single-native-ref out (* 4 i)))))
          (values (f 0) (vec3 (f 1) (f 2) (f 3))))))))

(define (shape-derivs s p)
  "The gradient of the shape S at the point P, a vec3 (df/dx df/dy df/dz),
as libfive's shape-derivs returns it; shape-eval-derivs also gives the
value."
  (let-values (((v d) (shape-eval-derivs s p))) d))

;;; ------------------------------------------------------------------
;;; Text forms

(define (format-number fmt who writing?)
  (match fmt
    ('auto (if writing? (bad-arg who 2 fmt "sexp or vm") MPR_FORMAT_AUTO))
    ('sexp MPR_FORMAT_SEXP)
    ('vm MPR_FORMAT_VM)
    ('frep (if writing? (bad-arg who 2 fmt "sexp or vm (.frep is read only)")
               MPR_FORMAT_FREP))
    (_ (bad-arg who 2 fmt (if writing? "sexp or vm" "auto, sexp, vm or frep")))))

(define (frep-flags flags who)
  (match flags
    ('auto MPR_FREP_AUTO) ('packed MPR_FREP_PACKED) ('default MPR_FREP_DEFAULT)
    (_ (bad-arg who 3 flags "auto, packed or default"))))

(define* (shape->string s #:optional (fmt 'sexp))
  "The shape S as text: FMT is sexp (one prefix S-expression; shared
subexpressions are written out each time) or vm (SSA clauses, one a line)."
  (let* ((s (ensure-shape s "shape->string"))
         (f (format-number fmt "shape->string" #t))
         (out (out-pointer))
         (len (make-bytevector (sizeof size_t) 0))
         (st (mpr-tree-print (shape-ptr s) f (bytevector->pointer out)
                             (bytevector->pointer len))))
    (check-status st "shape->string")
    (let* ((p (out-pointer-ref out))
           (n (bytevector-uint-ref len 0 (native-endianness) (sizeof size_t)))
           (str (pointer->string p n "UTF-8")))
      (libc-free p)
      str)))

(define* (string->shape str #:optional (fmt 'auto) #:key (frep 'auto))
  "Parse the text STR as a shape.  FMT is auto (sniffed), sexp, vm or frep;
FREP (auto, packed or default) says which opcode numbering a .frep uses.
Malformed text raises an mpr-error whose message reads LINE:COL: message."
  (unless (string? str) (bad-arg "string->shape" 1 str "string"))
  (let* ((bv (string->utf8 str))
         (out (out-pointer))
         (st (mpr-tree-parse (bytevector->pointer bv) (bytevector-length bv)
                             (format-number fmt "string->shape" #f)
                             (frep-flags frep "string->shape")
                             (bytevector->pointer out))))
    (check-status st "string->shape")
    (wrap-tree (out-pointer-ref out) "string->shape")))

(define (extension path)
  (let ((dot (string-rindex path #\.)))
    (if dot (string-downcase (substring path (+ dot 1))) "")))

(define* (load-shape path #:key (format 'auto) (frep 'auto))
  "Read a shape from the file PATH: .sexp, .vm and .frep by extension (or as
FORMAT says), .scm and .io (libfive Studio's) by evaluating the script with
load-scheme-shape.  Errors raise an mpr-error reading PATH:LINE:COL:
message."
  (unless (string? path) (bad-arg "load-shape" 1 path "string"))
  (if (and (eq? format 'auto) (member (extension path) '("scm" "io")))
      ((module-ref (resolve-interface '(mpr script)) 'load-scheme-shape) path)
      (let* ((out (out-pointer))
             (st (mpr-tree-load (string->pointer path)
                                (format-number format "load-shape" #f)
                                (frep-flags frep "load-shape")
                                (bytevector->pointer out))))
        (check-status st "load-shape")
        (wrap-tree (out-pointer-ref out) "load-shape"))))

(define* (save-shape s path #:optional fmt)
  "Write the shape S to the file PATH, as FMT (sexp or vm) or, when FMT is
not given, as the extension of PATH says (.sexp or .vm).  The file appears
whole or not at all: the text goes to a temporary file beside PATH, which
is synced and renamed onto it, so a full disk or an error leaves the
previous file as it was."
  (let* ((s (ensure-shape s "save-shape"))
         (fmt (or fmt
                  (match (extension path)
                    ("vm" 'vm) ("sexp" 'sexp)
                    (_ (bad-arg "save-shape" 2 path "a .sexp or .vm file name")))))
         (f (format-number fmt "save-shape" #t)))
    (unless (string? path) (bad-arg "save-shape" 2 path "string"))
    (check-status (mpr-tree-save (shape-ptr s) (string->pointer path) f) "save-shape")))

(define (shape-save s path)
  "libfive's name for save-shape: write the shape S to the file PATH, as
.sexp or .vm by its extension (libmpr writes no .frep)."
  (save-shape s path))

(define (shape-load path)
  "libfive's name for load-shape: read a shape from the file PATH (.frep,
.vm, .sexp, or a Scheme script)."
  (load-shape path))

(define (shape-tree-id s)
  "libfive's name for shape-id: an integer naming the node of S."
  (shape-id s))

;;; ------------------------------------------------------------------
;;; Backends: explicit lifetime, never finalized.

(define-record-type <backend>
  (%make-backend ptr)
  backend?
  (ptr backend-ptr set-backend-ptr!))

(set-record-type-printer!
 <backend>
 (lambda (be port)
   (if (backend-ptr be)
       (format port "#<backend ~a: ~a>" (backend-name be) (backend-device be))
       (format port "#<backend (closed)>"))))

(define (->name x who)
  (cond ((symbol? x) (symbol->string x))
        ((string? x) x)
        (else (bad-arg who 1 x "backend name (symbol or string)"))))

(define* (open-backend name #:key (device -1))
  "Open the backend NAME (cpu, cuda or opencl, as a symbol or string) on
DEVICE (-1: the default one).  Close it with close-backend; the garbage
collector never does, because a backend holds device resources."
  (let* ((out (out-pointer))
         (st (mpr-backend-new (string->pointer (->name name "open-backend"))
                              device (bytevector->pointer out))))
    (check-status st "open-backend")
    (%make-backend (out-pointer-ref out))))

(define (close-backend be)
  "Release the backend BE and its device resources.  Closing a closed
backend does nothing."
  (unless (backend? be) (bad-arg "close-backend" 1 be "backend"))
  (let ((p (backend-ptr be)))
    (when p
      (set-backend-ptr! be #f)
      (mpr-backend-free p))))

(define* (call-with-backend name proc #:key (device -1))
  "Open the backend NAME, call PROC with it and close it when PROC returns
or exits non-locally; return what PROC returns."
  (let ((be #f))
    (dynamic-wind
      (lambda () (set! be (open-backend name #:device device)))
      (lambda () (proc be))
      (lambda () (close-backend be)))))

(define (live-backend-ptr be who)
  (unless (backend? be) (bad-arg who 1 be "backend"))
  (or (backend-ptr be)
      (raise-mpr-error who MPR_ERR_INVALID "the backend is closed")))

(define (backend-open? be)
  "True if the backend BE has not been closed."
  (and (backend? be) (backend-ptr be) #t))

(define (backend-name be)
  "The name of the backend BE: \"cpu\", \"cuda\" or \"opencl\"."
  (pointer->string (mpr-backend-name (live-backend-ptr be "backend-name"))))

(define (backend-device be)
  "A description of the device of the backend BE."
  (pointer->string (mpr-backend-device (live-backend-ptr be "backend-device"))))

(define (backend-available? name)
  "True if the backend NAME was compiled into libmpr."
  (= 1 (mpr-backend-available (string->pointer (->name name "backend-available?")))))

(define (backend-list)
  "The names of the backends compiled into libmpr, as a list of strings."
  (let ((base (pointer-address (mpr-backend-list))) (w (sizeof '*)))
    (let loop ((i 0) (acc '()))
      (let ((p (dereference-pointer (make-pointer (+ base (* i w))))))
        (if (null-pointer? p)
            (reverse acc)
            (loop (+ i 1) (cons (pointer->string p) acc)))))))

;;; ------------------------------------------------------------------
;;; Images: pixels live in a bytevector, so the garbage collector sees and
;;; frees them; the C struct is made for each call.

(define-record-type <image>
  (%make-image width height format stride data)
  image?
  (width image-width)
  (height image-height)
  (format image-format)
  (stride image-stride)
  (data image-bytevector))

(set-record-type-printer!
 <image>
 (lambda (img port)
   (format port "#<image ~ax~a ~a>" (image-width img) (image-height img)
           (image-format img))))

(define (pixel-format-number f who)
  (match f
    ('gray8 MPR_PIXEL_GRAY8) ('gray16 MPR_PIXEL_GRAY16) ('rgb8 MPR_PIXEL_RGB8)
    ('bit1 MPR_PIXEL_BIT1)
    (_ (bad-arg who 3 f "gray8, gray16, rgb8 or bit1"))))

(define (pixel-bytes f) (match f ('gray8 1) ('gray16 2) ('rgb8 3)))

(define (row-bytes f width)
  (if (eq? f 'bit1) (quotient (+ width 7) 8) (* width (pixel-bytes f))))

(define (make-image width height format)
  "A zeroed WIDTH x HEIGHT image of FORMAT: gray8, gray16, rgb8, or bit1
(a 2D mask of one bit a pixel, eight pixels a byte, the leftmost in the
least significant bit)."
  (unless (and (exact-integer? width) (> width 0)) (bad-arg "make-image" 1 width "positive integer"))
  (unless (and (exact-integer? height) (> height 0)) (bad-arg "make-image" 2 height "positive integer"))
  (pixel-format-number format "make-image")
  (let ((stride (row-bytes format width)))
    (%make-image width height format stride (make-bytevector (* stride height) 0))))

(define (image-struct img)
  ;; An mpr_image describing IMG; the bytevector must outlive its use.
  (make-c-struct %mpr-image-type
                 (list (image-width img) (image-height img) (image-stride img)
                       (pixel-format-number (image-format img) "image")
                       (bytevector->pointer (image-bytevector img)))))

(define (image-ref img x y)
  "The pixel of the image IMG in column X and row Y (row 0 is the top): an
integer for gray images (0 or 1 for bit1 ones), a list (R G B) for rgb8
ones."
  (unless (image? img) (bad-arg "image-ref" 1 img "image"))
  (unless (and (exact-integer? x) (< -1 x (image-width img))) (bad-arg "image-ref" 2 x "column index"))
  (unless (and (exact-integer? y) (< -1 y (image-height img))) (bad-arg "image-ref" 3 y "row index"))
  (let ((bv (image-bytevector img))
        (i (+ (* y (image-stride img))
              (if (eq? (image-format img) 'bit1) (quotient x 8) (* x (pixel-bytes (image-format img)))))))
    (match (image-format img)
      ('bit1 (logand (ash (bytevector-u8-ref bv i) (- (remainder x 8))) 1))
      ('gray8 (bytevector-u8-ref bv i))
      ('gray16 (bytevector-u16-native-ref bv i))
      ('rgb8 (list (bytevector-u8-ref bv i) (bytevector-u8-ref bv (+ i 1))
                   (bytevector-u8-ref bv (+ i 2)))))))

(define (image-coverage img)
  "The fraction of the pixels of IMG that are not zero (black)."
  (unless (image? img) (bad-arg "image-coverage" 1 img "image"))
  (if (eq? (image-format img) 'bit1)
      (let ((w (image-width img)) (h (image-height img)))
        (let loop ((y 0) (x 0) (count 0))
          (cond ((= y h) (/ count (* w h) 1.0))
                ((= x w) (loop (+ y 1) 0 count))
                (else (loop y (+ x 1) (+ count (image-ref img x y)))))))
      (image-coverage-bytes img)))

(define (image-coverage-bytes img)
  (let* ((bv (image-bytevector img)) (n (pixel-bytes (image-format img)))
         (w (image-width img)) (h (image-height img)) (stride (image-stride img)))
    (let loop ((y 0) (x 0) (count 0))
      (cond ((= y h) (/ count (* w h) 1.0))
            ((= x w) (loop (+ y 1) 0 count))
            (else
             (let* ((i (+ (* y stride) (* x n)))
                    (nz (let byte ((k 0))
                          (and (< k n) (or (not (zero? (bytevector-u8-ref bv (+ i k))))
                                           (byte (+ k 1)))))))
               (loop y (+ x 1) (if nz (+ count 1) count))))))))

(define (image-write-png img path)
  "Write the image IMG to the file PATH as PNG."
  (unless (image? img) (bad-arg "image-write-png" 1 img "image"))
  (unless (string? path) (bad-arg "image-write-png" 2 path "string"))
  (let ((s (image-struct img)))
    (check-status (mpr-image-write-png s (string->pointer path)) "image-write-png")
    (image-bytevector img)              ; keeps the pixels alive until here
    *unspecified*))

;;; ------------------------------------------------------------------
;;; Rendering

(define (parse-size size who three?)
  (define (dim? n) (and (exact-integer? n) (> n 0)))
  (match size
    ((? dim? n) (if three? (list n n n) (list n n 1)))
    (((? dim? w) (? dim? h)) (if three? (list w h (max w h)) (list w h 1)))
    (((? dim? w) (? dim? h) (? dim? d)) (list w h (if three? d 1)))
    (_ (bad-arg who 2 size "size: N, (W H) or (W H D)"))))

(define (parse-bounds b who)
  ;; Two lists of three reals: the lower and upper corners of the view.
  (define (real-list l)
    (map (lambda (v) (if (real? v) (exact->inexact v)
                         (bad-arg who 2 b "bounds with real coordinates")))
         l))
  (match b
    (#f (values '(-1. -1. -1.) '(1. 1. 1.)))
    ((? real? r) (let ((r (abs (exact->inexact r))))
                   (values (list (- r) (- r) (- r)) (list r r r))))
    ((((? real? x0) . (? real? x1)) ((? real? y0) . (? real? y1)) . rest)
     (match rest
       (() (let ((h (/ (max (- x1 x0) (- y1 y0)) 2)))
             (values (real-list (list x0 y0 (- h))) (real-list (list x1 y1 h)))))
       ((((? real? z0) . (? real? z1)))
        (values (real-list (list x0 y0 z0)) (real-list (list x1 y1 z1))))
       (_ (bad-arg who 2 b "bounds"))))
    (((? point-like? lo) (? point-like? hi))
     (let ((lo3 (vec->list (->vec3 lo who))) (hi3 (vec->list (->vec3 hi who))))
       (if (or (and (vec2? lo) (vec2? hi)) (and (list? lo) (= 2 (length lo))))
           ;; 2D corners: z spans as far as the larger of x and y.
           (let ((h (/ (max (- (car hi3) (car lo3)) (- (cadr hi3) (cadr lo3))) 2)))
             (values (real-list (list (car lo3) (cadr lo3) (- h)))
                     (real-list (list (car hi3) (cadr hi3) h))))
           (values (real-list lo3) (real-list hi3)))))
    (_ (bad-arg who 2 b "bounds: R, (LOWER UPPER) or ((X0 . X1) (Y0 . Y1) [(Z0 . Z1)])"))))

(define (parse-matrix m perspective who)
  (let ((rows (match m
                (#f (list 1. 0. 0. 0.  0. 1. 0. 0.  0. 0. 1. 0.  0. 0. 0. 1.))
                (((? real? a) ...) (if (= (length a) 16) (map exact->inexact a)
                                       (bad-arg who 2 m "4x4 matrix")))
                ((((? real? a) ...) ...)
                 (let ((flat (concatenate a)))
                   (if (and (= (length a) 4) (= (length flat) 16))
                       (map exact->inexact flat)
                       (bad-arg who 2 m "4x4 matrix"))))
                (_ (bad-arg who 2 m "4x4 matrix")))))
    (if perspective
        (begin
          (unless (real? perspective) (bad-arg who 2 perspective "real number"))
          (append (list-head rows 14) (list (exact->inexact perspective))
                  (list-tail rows 15)))
        rows)))

(define (precision-number p who)
  (match p
    ('sound MPR_PRECISION_SOUND) ('fast MPR_PRECISION_FAST) ('f64 MPR_PRECISION_F64)
    (_ (bad-arg who 2 p "sound, fast or f64"))))

(define (make-params threads precision brute light stats who)
  (unless (and (exact-integer? threads) (>= threads 0))
    (bad-arg who 2 threads "thread count (0 = all cores)"))
  (let ((light (match light
                 (#f '(0. 0. 0.))
                 (_ (map (lambda (v) (coordinate v who 2)) (vec->list (->vec3 light who)))))))
    (make-c-struct %mpr-render-params-type
                   (append (list threads (precision-number precision who)
                                 (if brute 1 0) stats)
                           light
                           (list %null-pointer %null-pointer 0)))))   ; no trace, images to the host

(define (stats-buffer) (make-c-struct %mpr-stats-type (make-list (length %mpr-stats-type) 0)))

(define (parse-stats p)
  (let* ((v (parse-c-struct p %mpr-stats-type))
         (levels (car v)))
    (define (field k) (list-head (list-tail v (+ 1 (* k MPR_STATS_LEVELS))) levels))
    (let ((tail (list-tail v (+ 1 (* 7 MPR_STATS_LEVELS)))))
      `((levels . ,levels)
        (tile-size . ,(field 0)) (tiles . ,(field 1)) (filled . ,(field 2))
        (empty . ,(field 3)) (ambiguous . ,(field 4)) (culled . ,(field 5))
        (tape-sum . ,(field 6))
        (points . ,(list-ref tail 0)) (point-clauses . ,(list-ref tail 1))
        (interval-clauses . ,(list-ref tail 2)) (root-clauses . ,(list-ref tail 3))
        (samples . ,(list-ref tail 4)) (device-ms . ,(list-ref tail 5))))))

(define (with-backend-arg backend who proc)
  (cond ((backend? backend) (proc backend))
        ((or (symbol? backend) (string? backend)) (call-with-backend backend proc))
        (else (bad-arg who 2 backend "backend or backend name"))))

(define (render-status st be-ptr who)
  (unless (= st MPR_OK)
    (let ((msg (pointer->string (mpr-backend-errmsg be-ptr))))
      (raise-mpr-error who st (if (string-null? msg) (library-message) msg)))))

(define (view-struct w h d lower upper matrix)
  (make-c-struct %mpr-view-type (append (list w h d) lower upper matrix)))

(define (check-view view dims who)
  ;; libmpr's verdict on VIEW (the size limits, finite ordered bounds)
  ;; before the image is allocated: a view too large fails at once instead
  ;; of after allocating gigabytes for its image.
  (let ((p (make-bytevector 12 0)))
    (check-status (mpr-view-sample view dims 0 0 0 (bytevector->pointer p)) who)))

(define (with-vars shape vars who)
  (if (null? vars)
      shape
      (begin (check-bindings vars who) (shape-bind shape vars))))

(define* (render-2d shape #:key (size 512) (bounds #f) (z #f) (backend 'cpu)
                    (precision 'sound) (threads 0) (brute #f) (matrix #f)
                    (perspective #f) (stats #f) (vars '()) (format 'gray8))
  "Render the slice of SHAPE at height Z (default: the middle of the z
bounds) as a gray8 mask image: 255 where the shape is negative, else 0
(FORMAT bit1: a bit1 image, 1 where negative, an eighth of the memory).
SIZE is N or (W H) pixels; BOUNDS is a half-width R, two corners (LOWER
UPPER), or ((X0 . X1) (Y0 . Y1)), default [-1, 1].  BACKEND is a backend
or a backend name (opened and closed around the call); PRECISION is sound,
fast or f64.  VARS binds free variables for this render, as shape-bind
does (no recompilation).  With #:stats #t, return two values: the image and
an alist of the render's counters."
  (let ((shape (with-vars (ensure-shape shape "render-2d") vars "render-2d")))
    (match (parse-size size "render-2d" #f)
      ((w h _)
       (let-values (((lower upper) (parse-bounds bounds "render-2d")))
         (let* ((zs (if z (coordinate z "render-2d" 2) #f))
                (lower (if zs (list (car lower) (cadr lower) zs) lower))
                (upper (if zs (list (car upper) (cadr upper) zs) upper))
                (view (view-struct w h 1 lower upper
                                   (parse-matrix matrix perspective "render-2d")))
                (_ (check-view view 2 "render-2d"))
                (st-buf (if stats (stats-buffer) %null-pointer))
                (params (make-params threads precision brute #f st-buf "render-2d"))
                (img (if (memq format '(gray8 bit1))
                         (make-image w h format)
                         (bad-arg "render-2d" "#:format" format "gray8 or bit1")))
                (tape (shape-tape shape "render-2d")))
           (with-backend-arg
            backend "render-2d"
            (lambda (be)
              (let ((p (live-backend-ptr be "render-2d")))
                (render-status (mpr-render-2d p tape view params (image-struct img))
                               p "render-2d"))))
           (if stats (values img (parse-stats st-buf)) img)))))))

(define* (render-3d shape #:key (size 512) (bounds #f) (mode 'shaded)
                    (backend 'cpu) (precision 'sound) (threads 0) (brute #f)
                    (light #f) (matrix #f) (perspective #f) (stats #f) (vars '()))
  "Render SHAPE as a volume seen along -z and return an image according to
MODE: shaded (gray8 lit surface), shaded-rgb (rgb8), normals (rgb8 screen
space normals) or depth (gray16, z index + 1 of the nearest filled voxel, 0
where empty).  SIZE is N, (W H) or (W H D) voxels (depth defaults to the
larger of W and H); BOUNDS as for render-2d plus an optional z range;
LIGHT a direction towards the light; PERSPECTIVE sets w = 1 + p z; MATRIX
a 4x4 row-major model transform.  Other keywords (VARS too) as for
render-2d."
  (let ((shape (with-vars (ensure-shape shape "render-3d") vars "render-3d")))
    (match (parse-size size "render-3d" #t)
      ((w h d)
       (let-values (((lower upper) (parse-bounds bounds "render-3d")))
         (let* ((view (view-struct w h d lower upper
                                   (parse-matrix matrix perspective "render-3d")))
                (_ (check-view view 3 "render-3d"))
                (st-buf (if stats (stats-buffer) %null-pointer))
                (params (make-params threads precision brute light st-buf "render-3d"))
                (img (match mode
                       ('shaded (make-image w h 'gray8))
                       ('shaded-rgb (make-image w h 'rgb8))
                       ('normals (make-image w h 'rgb8))
                       ('depth (make-image w h 'gray16))
                       (_ (bad-arg "render-3d" 2 mode "shaded, shaded-rgb, normals or depth"))))
                (out (image-struct img))
                (tape (shape-tape shape "render-3d")))
           (with-backend-arg
            backend "render-3d"
            (lambda (be)
              (let ((p (live-backend-ptr be "render-3d")))
                (render-status
                 (match mode
                   ('depth (mpr-render-3d p tape view params out %null-pointer %null-pointer))
                   ('normals (mpr-render-3d p tape view params %null-pointer out %null-pointer))
                   (_ (mpr-render-3d p tape view params %null-pointer %null-pointer out)))
                 p "render-3d"))))
           (if stats (values img (parse-stats st-buf)) img)))))))
