;;; guile-kernel.scm -- (mpr kernel): shapes, arithmetic, inspection,
;;; remapping, evaluation, text forms, errors, backends and images.

(use-modules (srfi srfi-64) (srfi srfi-1) (srfi srfi-11) (ice-9 match) (ice-9 regex)
             (ice-9 rdelim) (rnrs bytevectors)
             (mpr kernel) (mpr vec) ((mpr stdlib) #:select (circle sphere move scale-x)))

(define (near? a b) (< (abs (- a b)) 1e-5))

(test-begin "guile-kernel")

;;; ------------------------------------------------------------------
(test-group "building shapes"
  (define c (lambda-shape (x y z) (- (sqrt (+ (square x) (square y))) 1)))
  (test-assert "lambda-shape gives a shape" (shape? c))
  (test-assert "numbers are not shapes" (not (shape? 1)))
  (test-equal "circle inside" #t (< (shape-eval c 0 0 0) 0))
  (test-equal "circle outside" #t (> (shape-eval c 2 0 0) 0))
  (test-assert "circle value" (near? (shape-eval c 3 4 0) 4))
  (test-assert "2D formals" (near? (shape-eval (lambda-shape (x y) (- x y)) 3 1 7) 2))
  (test-assert "1D formals" (near? (shape-eval (lambda-shape (x) (* 2 x)) 3 1 7) 6))
  (test-assert "rest formals" (near? (shape-eval (lambda-shape v (apply + v)) 1 2 3) 6))
  (test-assert "a number body is a constant shape"
    (shape-constant? (lambda-shape (x y z) 5)))
  (define-shape (plane x y z) (- z 0.5))
  (test-assert "define-shape" (and (shape? plane) (near? (shape-eval plane 0 0 1) 0.5)))
  (test-assert "make-shape by S-expression name"
    (near? (shape-eval (make-shape '+ (make-shape 'x) 2) 1 0 0) 3))
  (test-assert "make-shape by .vm name"
    (near? (shape-eval (make-shape 'ln (make-shape 'y)) 0 1 0) 0))
  (test-assert "number->shape" (= (shape-value (number->shape 2.5)) 2.5))
  (test-assert "ensure-shape passes shapes" (let ((x (shape-x))) (eq? (ensure-shape x) x))))

;;; ------------------------------------------------------------------
(test-group "numbers stay numbers"
  (test-equal "+" 6 (+ 1 2 3))
  (test-equal "-" -1 (- 1 2))
  (test-equal "min" 1 (min 3 1 2))
  (test-assert "sqrt" (= (sqrt 16) 4))
  (test-assert "atan 2 args" (near? (atan 1 1) (/ 3.141592653589793 4)))
  (test-equal "square" 9 (square 3))
  (test-equal "expt" 8 (expt 2 3))
  (test-equal "modulo" 2 (modulo 7 5)))

;;; ------------------------------------------------------------------
(test-group "arithmetic on shapes"
  (define x (shape-x)) (define y (shape-y)) (define z (shape-z))
  (define (at s) (shape-eval s 0.3 -0.7 2))
  (define-syntax-rule (same name shape-expr number-expr)
    (test-assert name (near? (at shape-expr) number-expr)))
  (same "x + 1" (+ x 1) 1.3)
  (same "1 + x" (+ 1 x) 1.3)
  (same "n-ary +" (+ x y z 1) 2.6)
  (same "apply +" (apply + (list x y z)) 1.6)
  (same "unary -" (- y) 0.7)
  (same "binary -" (- x y) 1.0)
  (same "n-ary -" (- z x y) 2.4)
  (same "*" (* 2 x y) -0.42)
  (same "/" (/ z 4) 0.5)
  (same "unary /" (/ z) 0.5)
  (same "min" (min x y z) -0.7)
  (same "max" (max x y z) 2)
  (same "min with a number" (min x 0.1) 0.1)
  (same "abs" (abs y) 0.7)
  (same "sqrt" (sqrt z) (sqrt 2))
  (same "square" (square y) 0.49)
  (same "sin" (sin x) (sin 0.3))
  (same "cos" (cos x) (cos 0.3))
  (same "tan" (tan x) (tan 0.3))
  (same "asin" (asin x) (asin 0.3))
  (same "acos" (acos x) (acos 0.3))
  (same "atan" (atan x) (atan 0.3))
  (same "atan2" (atan y x) (atan -0.7 0.3))
  (same "exp" (exp x) (exp 0.3))
  (same "log" (log z) (log 2))
  (same "expt 2 is square" (expt y 2) 0.49)
  (same "expt 3" (expt z 3) 8)
  (same "expt shape exponent" (expt 2 z) 4)
  (same "modulo" (modulo y 0.5) 0.3)
  (test-assert "expt 2 makes one node" (memq (shape-op (expt y 2)) '(square *)))
  (test-equal "atan of two makes atan2" 'atan2 (shape-op (atan y x)))
  (test-assert "identities fold" (shape-equal? (+ x 0) x))
  (test-assert "constants fold" (shape-constant? (+ (number->shape 1) 2))))

;;; ------------------------------------------------------------------
(test-group "inspection"
  (define x (shape-x)) (define y (shape-y))
  (define s (+ (* x 2) y))
  (test-equal "op" '+ (shape-op s))
  (test-equal "coordinate op" 'x (shape-op x))
  (test-equal "children" 2 (length (shape-children s)))
  (test-assert "child is the product" (shape-equal? (car (shape-children s)) (* x 2)))
  (test-equal "leaf has no children" '() (shape-children x))
  (test-equal "size" 5 (shape-size s))
  (test-assert "hash-consing: built twice, same node" (shape-equal? s (+ (* x 2) y)))
  (test-assert "equal? on shapes" (equal? s (+ (* x 2) y)))
  (test-assert "different shapes differ" (not (shape-equal? s (+ (* x 3) y))))
  (test-equal "value of a non-constant" #f (shape-value s))
  (test-equal "clause count" 2 (shape-clause-count s))
  (test-assert "write shows the expression"
    (string-contains (with-output-to-string (lambda () (write s))) "(+ (* x 2) y)"))
  (test-assert "write of a huge shape is short"
    (< (string-length (with-output-to-string
                        (lambda () (write (fold (lambda (i acc) (+ acc (* i x))) x (iota 500))))))
       120)))

;;; ------------------------------------------------------------------
(test-group "remapping"
  (define c (lambda-shape (x y z) (- (sqrt (+ (square x) (square y))) 1)))
  (define moved (remap-shape (c x y z) (- x 5) y z))
  (test-assert "moved circle inside at its new center" (< (shape-eval moved 5 0 0) 0))
  (test-assert "moved circle outside at the origin" (> (shape-eval moved 0 0 0) 0))
  (test-assert "identity remap returns the same node"
    (shape-equal? c (remap-shape (c x y z) x y z)))
  (test-assert "shape-remap with numbers"
    (near? (shape-eval (shape-remap (shape-x) 3 0 0) 0 0 0) 3))
  (test-assert "swap x and y"
    (shape-equal? (remap-shape ((- (shape-x) (shape-y)) x y z) y x z)
                  (- (shape-y) (shape-x))))
  ;; A chain 200000 deep: rebuilt with an explicit stack, not recursion.
  (let* ((n 200000)
         (deep (let loop ((i 0) (s (shape-x)))
                 (if (= i n) s (loop (+ i 1) (sin (+ s 1e-3))))))
         (r (remap-shape (deep x y z) (* 2 x) y z)))
    (test-assert "deep chain remapped" (shape? r))
    ;; r has the constant 2 and the product 2x on top of deep's nodes.
    (test-equal "deep chain size" (+ 2 (shape-size deep)) (shape-size r))))

;;; ------------------------------------------------------------------
(test-group "evaluation"
  (define s (lambda-shape (x y z) (+ (square x) (* 2 y) (- z))))
  (test-assert "point as list" (near? (shape-eval s '(1 2 3)) 2))
  (test-assert "point as vec3" (near? (shape-eval s (vec3 1 2 3)) 2))
  (test-assert "point as vec2 (z = 0)" (near? (shape-eval s (vec2 1 2)) 5))
  (test-assert "exact rationals" (near? (shape-eval s 1/2 0 0) 0.25))
  (match (shape-eval s '(-1 0 0) '(1 1 1))
    ((lo . hi)
     (test-assert "interval lower bound" (<= lo -1))
     (test-assert "interval upper bound" (>= hi 3))
     (test-assert "interval is tight enough" (and (> lo -1.01) (< hi 3.01)))))
  (let-values (((v g) (shape-eval-derivs s '(3 1 2))))
    (test-assert "derivs value" (near? v 9))
    (test-assert "derivs gradient" (and (near? (.x g) 6) (near? (.y g) 2) (near? (.z g) -1))))
  (let ((g (shape-derivs s #[3 1 2])))
    (test-assert "shape-derivs returns one vec3, as in libfive"
      (and (vec3? g) (near? (.x g) 6) (near? (.y g) 2) (near? (.z g) -1))))
  (test-assert "NaN interval is unknown"
    (match (shape-eval (sqrt (shape-x)) '(-1 0 0) '(1 0 0))
      ((lo . hi) (and (= lo -inf.0) (= hi +inf.0))))))

;;; ------------------------------------------------------------------
(test-group "text forms"
  (define s (lambda-shape (x y z) (max (- (sqrt (+ (square x) (square y))) 0.5) (- z 1))))
  (test-assert "shape->string sexp" (string-prefix? "(max" (shape->string s)))
  (test-assert "sexp round trip" (shape-equal? s (string->shape (shape->string s 'sexp))))
  (test-assert "vm round trip" (shape-equal? s (string->shape (shape->string s 'vm))))
  (test-assert "vm text names ops" (string-contains (shape->string s 'vm) "sqrt"))
  (test-assert "explicit sexp format" (shape-equal? (+ (shape-x) 1) (string->shape "(+ x 1)" 'sexp)))
  (let ((file (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-kernel-test-"
                             (number->string (getpid)))))
    (save-shape s (string-append file ".vm"))
    (save-shape s (string-append file ".sexp"))
    (test-assert "save/load .vm" (shape-equal? s (load-shape (string-append file ".vm"))))
    (test-assert "save/load .sexp" (shape-equal? s (load-shape (string-append file ".sexp"))))
    (call-with-output-file (string-append file ".scm")
      (lambda (port) (write '(define r 0.25) port)
                     (write '(lambda-shape (x y z) (- (sqrt (+ (* x x) (* y y))) r)) port)))
    (test-assert "load-shape of a .scm script"
      (near? (shape-eval (load-shape (string-append file ".scm")) 1 0 0) 0.75))
    (for-each (lambda (ext) (delete-file (string-append file ext))) '(".vm" ".sexp" ".scm")))
  ;; save-shape writes whole or not at all: a temporary file beside the
  ;; target, renamed onto it.
  (let* ((dir (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-kernel-atomic-"
                             (number->string (getpid))))
         (file (string-append dir "/model.vm"))
         (big (fold (lambda (k acc) (max acc (move (sphere 0.1) (vector (* 0.1 k) 0 0))))
                    (sphere 0.1) (iota 40)))
         (slurp (lambda (f) (call-with-input-file f (lambda (p) (read-string p))))))
    (mkdir dir)
    (save-shape (sphere 0.5) file)
    (let* ((old (slurp file))
           (reader (open-input-file file)))
      (save-shape big file)
      (test-assert "save-shape replaces the file: a reader of the old one still reads it whole"
        (string=? old (read-string reader)))
      (close-port reader)
      (test-assert "... and the new file holds the new shape" (shape-equal? big (load-shape file))))
    (save-shape (sphere 0.5) file)
    (let ((old (slurp file))
          (limit (call-with-values (lambda () (getrlimit 'fsize)) cons))
          (xfsz (sigaction SIGXFSZ)))
      ;; A full disk: files may not grow past 64 bytes (SIGXFSZ ignored,
      ;; so writes fail with EFBIG).
      (sigaction SIGXFSZ SIG_IGN)
      (setrlimit 'fsize 64 (cdr limit))
      (let ((raised (catch #t (lambda () (save-shape big file) #f)
                      (lambda (key . args) key))))
        (setrlimit 'fsize (car limit) (cdr limit))
        (sigaction SIGXFSZ (car xfsz) (cdr xfsz))
        (test-eq "save-shape on a full disk raises an mpr-error" 'mpr-error raised))
      (test-assert "... and leaves the previous file as it was" (string=? old (slurp file)))
      (test-equal "... and no temporary file behind" '("model.vm")
        (let ((d (opendir dir)))
          (let loop ((acc '()))
            (let ((e (readdir d)))
              (cond ((eof-object? e) (closedir d) acc)
                    ((member e '("." "..")) (loop acc))
                    (else (loop (cons e acc)))))))))
    (delete-file file)
    (rmdir dir)))

;;; ------------------------------------------------------------------
(test-group "errors"
  (define x (shape-x))
  (test-raises "string + shape" 'wrong-type-arg (+ "a" x))
  (test-raises "shape + string" 'wrong-type-arg (+ x "a"))
  (test-raises "string + number is still wrong-type-arg" 'wrong-type-arg (+ "a" 1))
  (test-raises "unary op on a string" 'wrong-type-arg (sqrt "a"))
  (test-raises "square of a symbol" 'wrong-type-arg (square 'a))
  (test-raises "min of a list" 'wrong-type-arg (min x '(1)))
  (test-raises "complex numbers are not shapes" 'wrong-type-arg (+ x 1+2i))
  (test-raises "shape-eval of a string" 'wrong-type-arg (shape-eval "circle" 0 0 0))
  (test-raises "shape-eval at a string" 'wrong-type-arg (shape-eval x "origin"))
  (test-raises "shape-eval at a bad coordinate" 'wrong-type-arg (shape-eval x 'a 0 0))
  (test-raises "remap with a string" 'wrong-type-arg (shape-remap x "x" 0 0))
  (test-raises "lambda-shape body not a shape" 'wrong-type-arg (lambda-shape (x y z) "no"))
  (test-raises "make-shape of an unknown op" 'wrong-type-arg (make-shape 'frobnicate x))
  (test-raises "shape->string in frep" 'wrong-type-arg (shape->string x 'frep))
  (test-raises "malformed S-expression" 'mpr-error (string->shape "(+ x"))
  (test-raises "unknown operator" 'mpr-error (string->shape "(frob x)" 'sexp))
  (test-raises "missing file" 'mpr-error (load-shape "/nonexistent/mpr/shape.vm"))
  (test-assert "parse error message has LINE:COL"
    (with-exception-handler
     (lambda (e) (and (mpr-error? e)
                      (eq? (mpr-error-status e) 'MPR_ERR_PARSE)
                      (string-match "^[0-9]+:[0-9]+: " (mpr-error-message e))
                      #t))
     (lambda () (string->shape "(+ x" 'sexp) #f)
     #:unwind? #t))
  (test-assert "load error message names the file"
    (with-exception-handler
     (lambda (e) (and (mpr-error? e)
                      (string-prefix? "/nonexistent/mpr/shape.vm" (mpr-error-message e))))
     (lambda () (load-shape "/nonexistent/mpr/shape.vm") #f)
     #:unwind? #t)))

;;; ------------------------------------------------------------------
(test-group "backends"
  (test-assert "cpu is listed" (member "cpu" (backend-list)))
  (test-assert "cpu is available" (backend-available? 'cpu))
  (test-assert "no such backend" (not (backend-available? "abacus")))
  (test-raises "opening an unknown backend" 'mpr-error (open-backend 'abacus))
  (let ((kept #f))
    (test-equal "call-with-backend returns the result" "cpu"
      (call-with-backend 'cpu (lambda (be) (set! kept be) (backend-name be))))
    (test-assert "closed afterwards" (not (backend-open? kept)))
    (test-raises "a closed backend is refused" 'mpr-error (backend-name kept))
    (test-raises "rendering with a closed backend" 'mpr-error
      (render-2d (shape-x) #:size 8 #:backend kept)))
  (let ((escaped #f))
    (catch 'oops
      (lambda () (call-with-backend "cpu" (lambda (be) (set! escaped be) (throw 'oops))))
      (lambda _ #f))
    (test-assert "closed after a non-local exit" (not (backend-open? escaped))))
  (let ((be (open-backend 'cpu)))
    (test-assert "device description" (string? (backend-device be)))
    (close-backend be)
    (close-backend be)
    (test-assert "closing twice is harmless" (not (backend-open? be))))
  (test-raises "close-backend of a string" 'wrong-type-arg (close-backend "cpu")))

;;; ------------------------------------------------------------------
(test-group "images"
  (define img (make-image 4 3 'rgb8))
  (test-equal "width" 4 (image-width img))
  (test-equal "height" 3 (image-height img))
  (test-equal "zeroed" '(0 0 0) (image-ref img 3 2))
  (test-equal "bytes" 36 (bytevector-length (image-bytevector img)))
  (test-equal "coverage of black" 0.0 (image-coverage img))
  (bytevector-u8-set! (image-bytevector img) 1 7)
  (test-equal "one pixel lit" '(0 7 0) (image-ref img 0 0))
  (test-assert "coverage" (near? (image-coverage img) (/ 1 12)))
  (test-raises "pixel out of range" 'wrong-type-arg (image-ref img 4 0))
  (test-raises "bad pixel format" 'wrong-type-arg (make-image 2 2 'cmyk))
  (test-raises "unwritable PNG path" 'mpr-error
    (image-write-png (make-image 2 2 'gray8) "/nonexistent/dir/x.png")))

;;; ------------------------------------------------------------------
(test-group "garbage collection"
  ;; Many short-lived shapes and tapes: finalizers release them while new
  ;; ones are built; nothing may crash or change meaning.
  (let loop ((i 0) (ok #t))
    (if (< i 20000)
        (let ((s (+ (shape-x) (* i 1e-3))))
          (when (zero? (modulo i 5000)) (gc))
          (loop (+ i 1) (and ok (near? (shape-eval s 1 0 0) (+ 1 (* i 1e-3))))))
        (test-assert "values survive collections" ok))))

;;; ------------------------------------------------------------------
(test-group "libfive's names and rules"
  (define x (shape-x))
  (define (at s . p) (shape-eval s p))
  (define (status-of thunk)
    (with-exception-handler (lambda (e) (and (mpr-error? e) (mpr-error-status e)))
      thunk #:unwind? #t))
  ;; expt with a fraction is libfive's real root, not powf.
  (test-assert "(expt x 1/3) of a negative number is its real cube root"
    (near? (at (expt x 1/3) -8 0 0) -2))
  (test-assert "(expt x 1/3) of a positive number" (near? (at (expt x 1/3) 27 0 0) 3))
  (test-assert "(expt x 1/2) of a negative number is NaN" (nan? (at (expt x 1/2) -4 0 0)))
  (test-assert "(expt x 2/3) is the cube root of the square" (near? (at (expt x 2/3) -8 0 0) 4))
  (test-assert "(expt x 1/3) has sound intervals"
    (match (shape-eval (expt x 1/3) '(-8 0 0) '(1 0 0))
      ((lo . hi) (and (<= lo -2) (>= hi 1)))))
  (test-assert "nth-root of numbers" (and (near? (nth-root -27 3) -3) (nan? (nth-root -4 2))))
  (test-assert "expt with a real exponent is powf" (near? (at (expt x 2.5) 4 0 0) 32))
  ;; compare, sign and nan-fill.
  (test-equal "compare of numbers" '(-1 0 1) (list (compare 1 2) (compare 2 2) (compare 3 2)))
  (test-equal "compare of shapes" '(-1.0 0.0 1.0)
    (map (lambda (v) (at (compare x 2) v 0 0)) '(1 2 3)))
  (test-equal "sign of shapes, down to the smallest subnormal" '(-1.0 -1.0 0.0 1.0 1.0)
    (map (lambda (v) (at (sign x) v 0 0)) '(-5 -1e-45 0 1e-45 5)))
  (test-equal "nan-fill of numbers" '(2 1) (list (nan-fill +nan.0 2) (nan-fill 1 2)))
  (if (op-available? 'nanfill)
      (test-assert "nan-fill of shapes" (near? (at (nan-fill (sqrt x) 7) -1 0 0) 7))
      (test-equal "nan-fill of shapes needs the opcode" 'MPR_ERR_UNSUPPORTED
        (status-of (lambda () (nan-fill (sqrt x) 7)))))
  (if (op-available? 'floor)
      (test-assert "floor of a shape" (near? (at (floor x) -1.5 0 0) -2))
      (test-equal "floor of a shape needs the opcode" 'MPR_ERR_UNSUPPORTED
        (status-of (lambda () (floor x)))))
  ;; Free variables.
  (if (free-variables-supported?)
      (test-assert "make-var makes a variable" (var? (make-var)))
      (test-equal "make-var needs libmpr's free variables" 'MPR_ERR_UNSUPPORTED
        (status-of make-var)))
  (test-assert "var? of a coordinate" (not (var? x)))
  (when (free-variables-supported?)
    ;; Binding values: the same tape, new values, no new compilation.
    (let* ((y (shape-y)) (z (shape-z))
           (r (make-var 0.5))
           (c (- (sqrt (+ (* x x) (* y y))) r))
           (big (shape-bind c `((,r . 0.8))))
           (img (lambda (s) (image-bytevector (render-2d s #:size 32))))
           (fixed (lambda (v) (- (sqrt (+ (* x x) (* y y))) v))))
      (test-assert "a variable's default is its value"
        (near? (shape-var-value c r) 0.5))
      (test-assert "shape-bind sets the value"
        (and (near? (shape-var-value big r) 0.8) (near? (at big 0 0 0) -0.8)))
      (test-assert "shape-bind leaves the shape it binds as it was"
        (near? (at c 0 0 0) -0.5))
      (test-equal "shape-bind keeps the clauses" (shape-clause-count c) (shape-clause-count big))
      (test-assert "a bound shape renders as the same shape with a constant"
        (and (bytevector=? (img big) (img (fixed 0.8)))
             (bytevector=? (img c) (img (fixed 0.5)))
             (not (bytevector=? (img big) (img c)))))
      (test-assert "render-2d #:vars binds for that render"
        (bytevector=? (image-bytevector (render-2d c #:size 32 #:vars `((,r . 0.8))))
                      (img (fixed 0.8))))
      (test-assert "render-3d #:vars binds for that render"
        (let ((ball (lambda (v) (- (sqrt (+ (* x x) (* y y) (* z z))) v))))
          (bytevector=? (image-bytevector (render-3d (ball r) #:size 24 #:mode 'depth
                                                     #:vars `((,r . 0.7))))
                        (image-bytevector (render-3d (ball 0.7) #:size 24 #:mode 'depth)))))
      (test-assert "shape-bind again keeps the values it does not name"
        (let* ((s (make-var 1))
               (e (shape-bind (shape-bind (* r s) `((,r . 2))) `((,s . 3)))))
          (near? (at e 0 0 0) 6)))
      (test-assert "a variable the shape does not use is ignored"
        (near? (at (shape-bind c `((,(make-var) . 9))) 0 0 0) -0.5))
      (test-equal "shape-var-value of a variable the shape does not use" #f
        (shape-var-value c (make-var)))
      (test-error "shape-bind takes (variable . value) pairs" 'wrong-type-arg
        (shape-bind c `((,x . 1))))
      (test-error "shape-bind takes real values" 'wrong-type-arg
        (shape-bind c `((,r . "1"))))))
  (test-assert "constant of a shape without variables is the shape"
    (shape-equal? (constant (sphere 1)) (sphere 1)))
  ;; Macros.
  (test-equal "values->list" '(1 2 3) (values->list (values 1 2) 3))
  (test-equal "values-from" '(1 2 3)
    (call-with-values (lambda () (values-from (values 1 2) 3)) list))
  (test-assert "sequence threads the first argument"
    (shape-equal? (sequence (circle 1) (move #[1 0]) (scale-x 2))
                  (scale-x (move (circle 1) #[1 0]) 2)))
  (test-equal "sequence of several values" 2
    (length (call-with-values (lambda () (sequence (values (circle 1) (circle 2)) (move #[1 0])))
              list)))
  (test-assert "(remap-shape s (x y z) ...), libfive's order"
    (shape-equal? (remap-shape (circle 1) (x y z) (- x 1) y z) (move (circle 1) #[1 0])))
  ;; Names.
  (test-assert "make-shape with libfive's opcode names"
    (and (near? (at (make-shape 'recip x) 4 0 0) 0.25)
         (near? (at (make-shape 'nth-root x 3) -8 0 0) -2)
         (shape-equal? (make-shape 'var-x) x)
         (near? (at (make-shape 'log x) 1 0 0) 0)))
  (test-equal "shape-tree-id is shape-id" (shape-id (sphere 1)) (shape-tree-id (sphere 1)))
  (let ((file (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-kernel-"
                             (number->string (getpid)) ".vm")))
    (shape-save (sphere 0.5) file)
    (test-assert "shape-save and shape-load" (shape-equal? (shape-load file) (sphere 0.5)))
    (delete-file file)))

(test-end "guile-kernel")
