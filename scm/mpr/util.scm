;;; (mpr util) -- small helpers that libfive's (libfive util) provides to
;;; scripts: clamp, mix and fold-shape.  They work on numbers and shapes
;;; alike.

(define-module (mpr util)
  #:use-module (srfi srfi-1)
  #:use-module (mpr kernel)
  #:export (clamp mix fold-shape))

(define (clamp a lower upper)
  "A held between LOWER and UPPER: (max LOWER (min UPPER A))."
  (max lower (min upper a)))

(define (mix a b h)
  "The blend of A and B by H: A where H = 0, B where H = 1, linear between
(H is meant to lie in [0, 1])."
  (+ (* b h) (* a (- 1 h))))

(define (fold-shape shape func vs)
  "Call FUNC once for each element V of the list VS, as (FUNC ACC V), where
ACC is SHAPE for the first call and then what the call before returned;
return the last result.  Meant for repeated shapes: (fold-shape s (lambda
(s i) (union s (move s (vec3 i 0 0)))) (iota 3))."
  (fold (lambda (v acc) (func acc v)) shape vs))
