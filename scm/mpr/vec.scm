;;; (mpr vec) -- 2- and 3-vectors for points, sizes and directions.
;;;
;;; A vector's components may be numbers or shapes (a shape is a scalar
;;; field), so the standard library can take parameterized positions.
;;; Loading this module enables the reader syntax #[x y] and #[x y z],
;;; which reads as (vec2 x y) and (vec3 x y z); the components are ordinary
;;; expressions.

(define-module (mpr vec)
  #:use-module (oop goops)
  #:use-module (ice-9 match)
  #:export (<vec2> <vec3> vec2 vec3 vec? vec2? vec3?
            .x .y .z vec->list
            ->vec2 ->vec3 point-like? vec-constructor
            dot cross norm normalize vec-lerp))

(define-class <vec2> ()
  (x #:init-keyword #:x #:getter vec2-x)
  (y #:init-keyword #:y #:getter vec2-y))

(define-class <vec3> ()
  (x #:init-keyword #:x #:getter vec3-x)
  (y #:init-keyword #:y #:getter vec3-y)
  (z #:init-keyword #:z #:getter vec3-z))

(define (vec2 x y)
  "Return the 2-vector (X Y).  The components may be numbers or shapes."
  (make <vec2> #:x x #:y y))

(define vec3
  (case-lambda
    "Return the 3-vector (X Y Z); (vec3 V Z) extends the 2-vector V.
The components may be numbers or shapes."
    ((v z) (if (vec2? v)
               (make <vec3> #:x (vec2-x v) #:y (vec2-y v) #:z z)
               (scm-error 'wrong-type-arg "vec3"
                          "Wrong type argument in position 1 (expecting vec2): ~s"
                          (list v) (list v))))
    ((x y z) (make <vec3> #:x x #:y y #:z z))))

(define (vec2? v) "True if V is a 2-vector." (is-a? v <vec2>))
(define (vec3? v) "True if V is a 3-vector." (is-a? v <vec3>))
(define (vec? v) "True if V is a 2- or 3-vector." (or (vec2? v) (vec3? v)))

(define-method (.x (v <vec2>)) (vec2-x v))
(define-method (.y (v <vec2>)) (vec2-y v))
(define-method (.z (v <vec2>)) 0)
(define-method (.x (v <vec3>)) (vec3-x v))
(define-method (.y (v <vec3>)) (vec3-y v))
(define-method (.z (v <vec3>)) (vec3-z v))

(define (vec->list v)
  "The components of the vector V as a list of two or three elements."
  (if (vec2? v) (list (vec2-x v) (vec2-y v))
      (list (vec3-x v) (vec3-y v) (vec3-z v))))

(define (point-like? p)
  "True if P can stand for a point: a vector, or a list or Scheme vector of
two or three elements."
  (or (vec? p)
      (and (list? p) (memv (length p) '(2 3)) #t)
      (and (vector? p) (memv (vector-length p) '(2 3)) #t)))

(define* (->vec3 p #:optional (who "->vec3"))
  "Coerce the point-like P (a vec2, vec3, or a list or vector of two or
three components) to a vec3; a 2D point gets z = 0."
  (match p
    ((? vec3?) p)
    ((? vec2?) (vec3 (vec2-x p) (vec2-y p) 0))
    ((x y) (vec3 x y 0))
    ((x y z) (vec3 x y z))
    (#(x y) (vec3 x y 0))
    (#(x y z) (vec3 x y z))
    (_ (scm-error 'wrong-type-arg who
                  "Wrong type argument (expecting a 2D or 3D point): ~s"
                  (list p) (list p)))))

(define* (->vec2 p #:optional (who "->vec2"))
  "Coerce the point-like P to a vec2, dropping any z component."
  (match p
    ((? vec2?) p)
    ((? vec3?) (vec2 (vec3-x p) (vec3-y p)))
    ((x y) (vec2 x y))
    ((x y _) (vec2 x y))
    (#(x y) (vec2 x y))
    (#(x y _) (vec2 x y))
    (_ (scm-error 'wrong-type-arg who
                  "Wrong type argument (expecting a 2D or 3D point): ~s"
                  (list p) (list p)))))

(define (vec-constructor . components)
  "A vec2 of two COMPONENTS, a vec3 of three: what libfive Studio's [x y z]
brackets make."
  (match components
    ((x y) (vec2 x y))
    ((x y z) (vec3 x y z))
    (_ (scm-error 'wrong-number-of-args "vec-constructor"
                  "a vector takes two or three components, not ~s"
                  (list components) #f))))

;;; Printing and equality

(define-method (write (v <vec2>) port)
  (format port "#[~s ~s]" (vec2-x v) (vec2-y v)))
(define-method (write (v <vec3>) port)
  (format port "#[~s ~s ~s]" (vec3-x v) (vec3-y v) (vec3-z v)))

(define-method (equal? (a <vec2>) (b <vec2>))
  (and (equal? (vec2-x a) (vec2-x b)) (equal? (vec2-y a) (vec2-y b))))
(define-method (equal? (a <vec3>) (b <vec3>))
  (and (equal? (vec3-x a) (vec3-x b)) (equal? (vec3-y a) (vec3-y b))
       (equal? (vec3-z a) (vec3-z b))))

;;; Arithmetic: component-wise between vectors of the same size; a scalar
;;; (a number or a shape) applies to every component.  A vec2 mixed with a
;;; vec3 is treated as a vec3 with z = 0.

(define (map2 f a b)
  (if (and (vec2? a) (vec2? b))
      (vec2 (f (vec2-x a) (vec2-x b)) (f (vec2-y a) (vec2-y b)))
      (let ((a (->vec3 a)) (b (->vec3 b)))
        (vec3 (f (vec3-x a) (vec3-x b)) (f (vec3-y a) (vec3-y b))
              (f (vec3-z a) (vec3-z b))))))

(define (map1 f a)
  (if (vec2? a)
      (vec2 (f (vec2-x a)) (f (vec2-y a)))
      (vec3 (f (vec3-x a)) (f (vec3-y a)) (f (vec3-z a)))))

(define-syntax-rule (define-vec-arith op)
  (begin
    (define-method (op (a <vec2>) (b <vec2>)) (map2 op a b))
    (define-method (op (a <vec3>) (b <vec3>)) (map2 op a b))
    (define-method (op (a <vec2>) (b <vec3>)) (map2 op a b))
    (define-method (op (a <vec3>) (b <vec2>)) (map2 op a b))
    (define-method (op (a <vec2>) (b <top>)) (map1 (lambda (c) (op c b)) a))
    (define-method (op (a <vec3>) (b <top>)) (map1 (lambda (c) (op c b)) a))
    (define-method (op (a <top>) (b <vec2>)) (map1 (lambda (c) (op a c)) b))
    (define-method (op (a <top>) (b <vec3>)) (map1 (lambda (c) (op a c)) b))))

(define-vec-arith +)
(define-vec-arith -)
(define-vec-arith *)
(define-vec-arith /)
(define-vec-arith min)
(define-vec-arith max)

(define-method (- (a <vec2>)) (map1 - a))
(define-method (- (a <vec3>)) (map1 - a))
(define-method (+ (a <vec2>)) a)
(define-method (+ (a <vec3>)) a)
(define-method (abs (a <vec2>)) (map1 abs a))
(define-method (abs (a <vec3>)) (map1 abs a))

(define (dot a b)
  "The dot product of the vectors A and B."
  (if (and (vec2? a) (vec2? b))
      (+ (* (vec2-x a) (vec2-x b)) (* (vec2-y a) (vec2-y b)))
      (let ((a (->vec3 a "dot")) (b (->vec3 b "dot")))
        (+ (* (vec3-x a) (vec3-x b)) (* (vec3-y a) (vec3-y b))
           (* (vec3-z a) (vec3-z b))))))

(define (cross a b)
  "The cross product of the 3-vectors A and B (2-vectors get z = 0)."
  (let ((a (->vec3 a "cross")) (b (->vec3 b "cross")))
    (vec3 (- (* (vec3-y a) (vec3-z b)) (* (vec3-z a) (vec3-y b)))
          (- (* (vec3-z a) (vec3-x b)) (* (vec3-x a) (vec3-z b)))
          (- (* (vec3-x a) (vec3-y b)) (* (vec3-y a) (vec3-x b))))))

(define (norm a)
  "The Euclidean length of the vector A."
  (sqrt (dot a a)))

(define (normalize a)
  "The vector A scaled to unit length."
  (/ a (norm a)))

(define (vec-lerp a b t)
  "The point (1 - T) A + T B between the points A and B."
  (+ (* a (- 1 t)) (* b t)))

;;; Reader syntax: #[x y] and #[x y z].

(define (skip-whitespace port)
  (let ((c (peek-char port)))
    (when (and (char? c) (char-whitespace? c))
      (read-char port)
      (skip-whitespace port))))

(read-hash-extend
 #\[
 (lambda (chr port)
   (let loop ((items '()))
     (skip-whitespace port)
     (let ((c (peek-char port)))
       (cond
        ((eof-object? c)
         (error "end of file inside #[ ... ]"))
        ((char=? c #\])
         (read-char port)
         (match (reverse items)
           ((x y) `((@ (mpr vec) vec2) ,x ,y))
           ((x y z) `((@ (mpr vec) vec3) ,x ,y ,z))
           (other (error "#[ ... ] takes two or three components, not" other))))
        (else (loop (cons (read port) items))))))))
