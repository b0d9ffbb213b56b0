;;; (mpr csg) -- constructive solid geometry on shapes.
;;;
;;; Shapes are fields negative inside.  Sharp operations are min and max;
;;; the blends and rounded or chamfered variants replace the crease where
;;; two surfaces meet by a fillet of a given size.  Every argument that is
;;; a size may be a number or a shape (a field), so sizes can vary in space.

(define-module (mpr csg)
  #:use-module (srfi srfi-1)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:export (union intersection difference inverse
            offset clearance shell
            blend-expt blend-expt-unit blend-rough blend blend-difference
            morph loft loft-between
            smooth-union smooth-intersection smooth-difference
            round-union round-intersection round-difference
            chamfer-union chamfer-intersection chamfer-difference
            emptiness everything))

(define (emptiness)
  "A shape that is empty everywhere (the constant +inf)."
  (number->shape +inf.0))

(define (everything)
  "A shape that is filled everywhere (the constant -inf)."
  (number->shape -inf.0))

(define (union . shapes)
  "The union of any number of shapes (min of their fields).  The union of
no shape is empty space, +inf."
  (if (null? shapes)
      (emptiness)
      (ensure-shape (reduce (lambda (b a) (min a b)) #f shapes) "union")))

(define (intersection . shapes)
  "The intersection of any number of shapes (max of their fields).  The
intersection of no shape is all of space, -inf."
  (if (null? shapes)
      (everything)
      (ensure-shape (reduce (lambda (b a) (max a b)) #f shapes) "intersection")))

(define (inverse a)
  "The complement of the shape A: inside becomes outside."
  (- a))

(define (difference a . bs)
  "The shape A with the shapes BS (any number) cut away."
  (if (null? bs)
      (ensure-shape a "difference")
      (intersection a (inverse (apply union bs)))))

(define (offset a o)
  "The shape A grown by O (a positive O expands it, a negative one shrinks
it); exact for exact distance fields."
  (- a o))

(define (clearance a b o)
  "The shape A minus the shape B expanded by O."
  (difference a (offset b o)))

(define (shell a o)
  "A hollow shell of thickness |O| just inside the surface of the shape A
(libfive's shell: A minus A shrunk by |O|, whatever the sign of O).  For a
shell outside the surface, take the shell of (inverse A)."
  (clearance a a (- (abs o))))

(define (blend-expt a b m)
  "Blend A and B by the exponential smooth minimum -log(e^-ma + e^-mb)/m:
larger M gives a sharper blend."
  (/ (- (log (+ (exp (- (* m a))) (exp (- (* m b)))))) m))

(define (blend-expt-unit a b m)
  "Blend A and B exponentially, with M scaled so that 0 < M < 1 gives
results close to those of blend-rough (M about the blend radius)."
  (blend-expt a b (/ 2.75 (* m m))))

(define (blend-rough a b m)
  "A fast, rough blend of A and B by M: the union with sqrt|a| + sqrt|b| - m.
It changes the field everywhere near both shapes and does not keep its
gradient."
  (union a b (- (+ (sqrt (abs a)) (sqrt (abs b))) m)))

(define blend blend-expt-unit)

(define* (blend-difference a b m #:optional (o 0))
  "Subtract the shape B, offset by O, from A with a blend of size M."
  (inverse (blend-expt-unit (inverse a) (offset b o) m)))

(define (morph a b m)
  "Interpolate between the shapes A (M = 0) and B (M = 1)."
  (+ (* a (- 1 m)) (* b m)))

(define (loft a b zmin zmax)
  "A solid between ZMIN and ZMAX whose section blends from the 2D shape A
at ZMIN to the 2D shape B at ZMAX."
  (lambda-shape (x y z)
    (max (- z zmax) (- zmin z)
         (/ (+ (* (- z zmin) b) (* (- zmax z) a)) (- zmax zmin)))))

(define (loft-between a b lower upper)
  "Like loft, between z = (.z LOWER) and (.z UPPER): the 2D shape A, drawn
at the xy position of LOWER, slides towards the position of UPPER as it
blends into B, drawn at the xy position of UPPER."
  (let* ((lower (->vec3 lower "loft-between"))
         (upper (->vec3 upper "loft-between")))
    (lambda-shape (x y z)
      (let* ((f (/ (- z (.z lower)) (- (.z upper) (.z lower))))
             (g (/ (- (.z upper) z) (- (.z upper) (.z lower))))
             (a* (remap-shape (a x y z)
                   (+ x (* f (- (.x lower) (.x upper))))
                   (+ y (* f (- (.y lower) (.y upper))))
                   z))
             (b* (remap-shape (b x y z)
                   (+ x (* g (- (.x upper) (.x lower))))
                   (+ y (* g (- (.y upper) (.y lower))))
                   z)))
        (loft a* b* (.z lower) (.z upper))))))

;;; Polynomial smooth operations (the quadratic smooth minimum): the fillet
;;; has width K and the fields are unchanged where |a - b| >= K.

(define (smooth-min a b k)
  (let ((h (/ (max (- k (abs (- a b))) 0) k)))
    (- (min a b) (* h h k 0.25))))

(define (smooth-union a b k)
  "Union of A and B with a polynomial fillet of width K."
  (smooth-min a b k))

(define (smooth-intersection a b k)
  "Intersection of A and B with a polynomial fillet of width K."
  (- (smooth-min (- a) (- b) k)))

(define (smooth-difference a b k)
  "A minus B with a polynomial fillet of width K."
  (smooth-intersection a (- b) k))

;;; Round and chamfer operations: the fillet is a quarter circle (or a 45
;;; degree flat) of radius R where two exact distance fields meet at right
;;; angles.

(define (round-union a b r)
  "Union of A and B with a circular fillet of radius R in the concave edge."
  (let ((ua (max (- r a) 0)) (ub (max (- r b) 0)))
    (- (max r (min a b)) (sqrt (+ (* ua ua) (* ub ub))))))

(define (round-intersection a b r)
  "Intersection of A and B with the convex edge rounded to radius R."
  (let ((ua (max (+ r a) 0)) (ub (max (+ r b) 0)))
    (+ (min (- r) (max a b)) (sqrt (+ (* ua ua) (* ub ub))))))

(define (round-difference a b r)
  "A minus B with the new edges rounded to radius R."
  (round-intersection a (- b) r))

(define (chamfer-union a b r)
  "Union of A and B with a 45 degree chamfer of size R in the concave edge."
  (min a b (* (- (+ a b) r) (sqrt 0.5))))

(define (chamfer-intersection a b r)
  "Intersection of A and B with the convex edge chamfered by R."
  (max a b (* (+ a b r) (sqrt 0.5))))

(define (chamfer-difference a b r)
  "A minus B with the new edges chamfered by R."
  (chamfer-intersection a (- b) r))
