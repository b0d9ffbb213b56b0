;;; (mpr shapes) -- primitive 2D and 3D shapes.
;;;
;;; 2D shapes live in the xy plane and extend forever along z (extrude them
;;; with extrude-z).  Sizes may be numbers or shapes; points are vec2, vec3
;;; or lists.  Unless said otherwise, fields are exact Euclidean distances
;;; or at least bounded by them (they never overestimate the distance), so
;;; offsets and blends behave.

(define-module (mpr shapes)
  #:use-module (srfi srfi-1)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:use-module (mpr csg)
  #:use-module (mpr transforms)
  #:export (circle ring polygon rectangle rounded-rectangle rectangle-exact
            rounded-rectangle-exact
            rectangle-centered-exact triangle ellipse capsule-2d
            box-mitered box cube box-mitered-centered box-centered cube-centered
            box-exact box-exact-centered rounded-box rounded-cube
            rounded-box-exact
            sphere ellipsoid capsule half-space
            cylinder-z cylinder cone-ang-z cone-ang cone-z cone right-cone-z
            pyramid-z pyramid torus-z torus gyroid gyroid-sheet
            pi))

(define pi 3.141592653589793)

(define origin2 (vec2 0 0))
(define origin3 (vec3 0 0 0))

;;; 2D

(define* (circle r #:optional (center origin2))
  "A disc of radius R about CENTER."
  (let ((c (->vec2 center "circle")))
    (lambda-shape (x y)
      (- (sqrt (+ (square (- x (.x c))) (square (- y (.y c))))) r))))

(define* (ring ro ri #:optional (center origin2))
  "An annulus of outer radius RO and inner radius RI about CENTER."
  (difference (circle ro center) (circle ri center)))

(define* (polygon r n #:optional (center origin2))
  "A regular polygon of N sides whose vertices are R from CENTER, with one
side at the top (parallel to the x axis)."
  (unless (and (exact-integer? n) (>= n 3))
    (scm-error 'wrong-type-arg "polygon"
               "Wrong type argument in position 2 (expecting an integer >= 3): ~s"
               (list n) (list n)))
  (let ((c (->vec2 center "polygon"))
        (apothem (* r (cos (/ pi n)))))
    (lambda-shape (x y)
      (let ((px (- x (.x c))) (py (- y (.y c))))
        (apply intersection
               (map (lambda (i)
                      (let ((a (/ (* 2 pi i) n)))
                        ;; the side whose outward normal is -y turned by A
                        (- (- (* (cos a) py) (* (sin a) px)) apothem)))
                    (iota n)))))))

(define (rectangle a b)
  "The rectangle with opposite corners A (lower left) and B (upper right)."
  (let ((a (->vec2 a "rectangle")) (b (->vec2 b "rectangle")))
    (lambda-shape (x y)
      (max (- (.x a) x) (- x (.x b)) (- (.y a) y) (- y (.y b))))))

(define* (rectangle-centered-exact size #:optional (center origin2))
  "A rectangle of SIZE (a 2D vector) about CENTER, with an exact distance
field (rounded outside the corners)."
  (let ((s (->vec2 size "rectangle-centered-exact"))
        (c (->vec2 center "rectangle-centered-exact")))
    (lambda-shape (x y)
      (let ((dx (- (abs (- x (.x c))) (/ (.x s) 2)))
            (dy (- (abs (- y (.y c))) (/ (.y s) 2))))
        (+ (min (max dx dy) 0)
           (sqrt (+ (square (max dx 0)) (square (max dy 0)))))))))

(define (rectangle-exact a b)
  "The rectangle between the corners A and B, with an exact distance field."
  (let ((a (->vec2 a "rectangle-exact")) (b (->vec2 b "rectangle-exact")))
    (rectangle-centered-exact (- b a) (/ (+ a b) 2))))

(define (rounded-rectangle a b r)
  "The rectangle between the corners A and B with its corners rounded to the
radius R, built as libfive builds it: the union of two rectangles and four
discs (so its field is not a distance outside the corners; see
rounded-rectangle-exact)."
  (let* ((a (->vec2 a "rounded-rectangle")) (b (->vec2 b "rounded-rectangle"))
         (x0 (.x a)) (y0 (.y a)) (x1 (.x b)) (y1 (.y b)))
    (union (rectangle (vec2 x0 (+ y0 r)) (vec2 x1 (- y1 r)))
           (rectangle (vec2 (+ x0 r) y0) (vec2 (- x1 r) y1))
           (circle r (vec2 (+ x0 r) (+ y0 r))) (circle r (vec2 (- x1 r) (- y1 r)))
           (circle r (vec2 (+ x0 r) (- y1 r))) (circle r (vec2 (- x1 r) (+ y0 r))))))

(define (rounded-rectangle-exact a b r)
  "The rectangle between the corners A and B with its corners rounded to the
radius R, with an exact distance field."
  (let* ((a (->vec2 a "rounded-rectangle-exact")) (b (->vec2 b "rounded-rectangle-exact")))
    (offset (rectangle-exact (+ a r) (- b r)) r)))

(define (half-plane p q)
  ;; libfive's half plane: negative on the left of the line from P to Q,
  ;; scaled by the length of PQ (not a distance).
  (lambda-shape (x y)
    (- (* (- (.y q) (.y p)) (- x (.x p))) (* (- (.x q) (.x p)) (- y (.y p))))))

(define (triangle a b c)
  "The triangle with corners A, B and C, in either order: as in libfive,
the union of the triangles of both windings, each the intersection of
three half-planes whose fields are the cross products (the distance to the
edge times its length)."
  (let ((a (->vec2 a "triangle")) (b (->vec2 b "triangle")) (c (->vec2 c "triangle")))
    (union (intersection (half-plane a b) (half-plane b c) (half-plane c a))
           (intersection (half-plane a c) (half-plane c b) (half-plane b a)))))

(define* (ellipse radii #:optional (center origin2))
  "An ellipse with the semi-axes RADII (a 2D vector) about CENTER.  The
field is a scaled circle's: exact on the surface, below the distance off it."
  (let ((r (->vec2 radii "ellipse")) (c (->vec2 center "ellipse")))
    (lambda-shape (x y)
      (* (- (sqrt (+ (square (/ (- x (.x c)) (.x r)))
                     (square (/ (- y (.y c)) (.y r)))))
            1)
         (min (.x r) (.y r))))))

(define (segment-distance p a b)
  ;; Distance from the point P to the segment AB (vectors of shapes).
  (let* ((pa (- p a)) (ba (- b a))
         (h (min 1 (max 0 (/ (dot pa ba) (dot ba ba))))))
    (norm (- pa (* ba h)))))

(define (capsule-2d a b r)
  "The 2D stadium of radius R around the segment from A to B."
  (let ((a (->vec2 a "capsule-2d")) (b (->vec2 b "capsule-2d")))
    (lambda-shape (x y) (- (segment-distance (vec2 x y) a b) r))))

;;; 3D boxes

(define (box-mitered a b)
  "The box with opposite corners A and B; its edges stay sharp when it is
offset."
  (let ((a (->vec3 a "box-mitered")) (b (->vec3 b "box-mitered")))
    (extrude-z (rectangle a b) (.z a) (.z b))))

(define box box-mitered)
(define cube box-mitered)

(define* (box-mitered-centered size #:optional (center origin3))
  "A box of SIZE (a 3D vector) about CENTER, with sharp edges when offset."
  (let ((s (->vec3 size "box-mitered-centered"))
        (c (->vec3 center "box-mitered-centered")))
    (box-mitered (- c (/ s 2)) (+ c (/ s 2)))))

(define box-centered box-mitered-centered)
(define cube-centered box-mitered-centered)

(define* (box-exact-centered size #:optional (center origin3))
  "A box of SIZE about CENTER with an exact distance field."
  (let ((s (->vec3 size "box-exact-centered"))
        (c (->vec3 center "box-exact-centered")))
    (lambda-shape (x y z)
      (let ((dx (- (abs (- x (.x c))) (/ (.x s) 2)))
            (dy (- (abs (- y (.y c))) (/ (.y s) 2)))
            (dz (- (abs (- z (.z c))) (/ (.z s) 2))))
        (+ (min 0 (max dx dy dz))
           (sqrt (+ (square (max dx 0)) (square (max dy 0)) (square (max dz 0)))))))))

(define (box-exact a b)
  "The box between the corners A and B with an exact distance field."
  (let ((a (->vec3 a "box-exact")) (b (->vec3 b "box-exact")))
    (box-exact-centered (- b a) (/ (+ a b) 2))))

(define (rounded-box a b r)
  "The box between the corners A and B with edges rounded by R, a fraction
from 0 (sharp) to 1 (fully round) of half its smallest side."
  (let* ((a (->vec3 a "rounded-box")) (b (->vec3 b "rounded-box"))
         (d (- b a))
         (radius (* r (/ (min (.x d) (.y d) (.z d)) 2))))
    (offset (box-exact (+ a radius) (- b radius)) radius)))

(define rounded-cube rounded-box)

(define (rounded-box-exact a b r)
  "The box between the corners A and B with edges and corners rounded to
the radius R (a length), with an exact distance field."
  (let ((a (->vec3 a "rounded-box-exact")) (b (->vec3 b "rounded-box-exact")))
    (offset (box-exact (+ a r) (- b r)) r)))

;;; Round 3D shapes

(define* (sphere r #:optional (center origin3))
  "A ball of radius R about CENTER."
  (let ((c (->vec3 center "sphere")))
    (lambda-shape (x y z)
      (- (sqrt (+ (square (- x (.x c))) (square (- y (.y c))) (square (- z (.z c)))))
         r))))

(define* (ellipsoid radii #:optional (center origin3))
  "An ellipsoid with the semi-axes RADII (a 3D vector) about CENTER.  The
field is a scaled sphere's: exact on the surface, below the distance off it."
  (let ((r (->vec3 radii "ellipsoid")) (c (->vec3 center "ellipsoid")))
    (lambda-shape (x y z)
      (* (- (sqrt (+ (square (/ (- x (.x c)) (.x r)))
                     (square (/ (- y (.y c)) (.y r)))
                     (square (/ (- z (.z c)) (.z r)))))
            1)
         (min (.x r) (.y r) (.z r))))))

(define (capsule a b r)
  "The capsule of radius R around the segment from the point A to B (a
cylinder with hemispherical ends), with an exact distance field."
  (let ((a (->vec3 a "capsule")) (b (->vec3 b "capsule")))
    (lambda-shape (x y z) (- (segment-distance (vec3 x y z) a b) r))))

(define* (half-space normal #:optional (point origin3))
  "The half of space behind the plane through POINT with normal NORMAL (the
normal points outside; the field is the distance when NORMAL is a unit
vector)."
  (let ((n (->vec3 normal "half-space")) (p (->vec3 point "half-space")))
    (lambda-shape (x y z)
      (+ (* (- x (.x p)) (.x n)) (* (- y (.y p)) (.y n)) (* (- z (.z p)) (.z n))))))

(define* (cylinder-z r h #:optional (base origin3))
  "A cylinder of radius R and height H along z, standing on the point BASE."
  (let ((b (->vec3 base "cylinder-z")))
    (extrude-z (circle r b) (.z b) (+ (.z b) h))))

(define cylinder cylinder-z)

(define* (cone-ang-z angle height #:optional (base origin3))
  "libfive's cone along z standing on BASE: the solid above BASE inside the
surface cos(ANGLE) r + sin(ANGLE) z = HEIGHT, r the distance from the axis
(so the side makes ANGLE with the axis, HEIGHT is the distance from BASE
to the side, and the apex is at HEIGHT / sin(ANGLE); see right-cone-z)."
  (let ((b (->vec3 base "cone-ang-z")))
    (move (lambda-shape (x y z)
            (max (- z)
                 (- (+ (* (cos angle) (sqrt (+ (square x) (square y))))
                       (* (sin angle) z))
                    height)))
          b)))

(define cone-ang cone-ang-z)

(define* (cone-z radius height #:optional (base origin3))
  "libfive's cone-z: (cone-ang-z (atan RADIUS HEIGHT) HEIGHT BASE), which is
wider and taller than RADIUS and HEIGHT say (see right-cone-z for a cone of
that radius and height)."
  (cone-ang-z (atan radius height) height base))

(define cone cone-z)

(define* (right-cone-z radius height #:optional (base origin3))
  "A right circular cone along z standing on BASE, with a base of RADIUS and
its apex HEIGHT above BASE; the field is the distance to the side surface
(the exact distance where that is the nearest surface)."
  (let ((b (->vec3 base "right-cone-z"))
        (angle (atan radius height)))
    (move (lambda-shape (x y z)
            (max (- z)
                 (- (+ (* (cos angle) (sqrt (+ (square x) (square y))))
                       (* (sin angle) z))
                    (* height (sin angle)))))
          b)))

(define (pyramid-z a b zmin height)
  "A pyramid on the rectangle with corners A and B (2D) at z = ZMIN, its apex
HEIGHT above the rectangle's center."
  (let* ((a (->vec2 a "pyramid-z")) (b (->vec2 b "pyramid-z"))
         (cx (/ (+ (.x a) (.x b)) 2)) (cy (/ (+ (.y a) (.y b)) 2))
         (hx (/ (- (.x b) (.x a)) 2)) (hy (/ (- (.y b) (.y a)) 2))
         (ztop (+ zmin height)))
    (lambda-shape (x y z)
      ;; Each side is the plane through a base edge and the apex.
      (let ((side (lambda (u half)
                    (/ (- (* u height) (* half (- ztop z)))
                       (sqrt (+ (square height) (square half)))))))
        (max (- zmin z)
             (side (- x cx) hx) (side (- cx x) hx)
             (side (- y cy) hy) (side (- cy y) hy))))))

(define pyramid pyramid-z)

(define* (torus-z ro ri #:optional (center origin3))
  "A torus about the z axis through CENTER: RO is the radius of the center
circle of the tube, RI the radius of the tube."
  (let ((c (->vec3 center "torus-z")))
    (lambda-shape (x y z)
      (let ((px (- x (.x c))) (py (- y (.y c))) (pz (- z (.z c))))
        (- (sqrt (+ (square (- ro (sqrt (+ (square px) (square py))))) (square pz)))
           ri)))))

(define torus torus-z)

(define (gyroid period thickness)
  "libfive's gyroid: the shell, THICKNESS thick (in units of its field, which
ranges over about [-1.5, 1.5]) on its negative side, of the surface
sin(x px/2pi) cos(y py/2pi) + sin(y py/2pi) cos(z pz/2pi) + sin(z pz/2pi)
cos(x px/2pi) = 0, where (px py pz) is PERIOD: it repeats every 4 pi^2 / px
along x, and so on.  See gyroid-sheet for one given by its repeat length."
  (let ((p (->vec3 period "gyroid")) (tau (* 2 pi)))
    (lambda-shape (x y z)
      (let ((u (/ (* x (.x p)) tau)) (v (/ (* y (.y p)) tau)) (w (/ (* z (.z p)) tau)))
        (shell (+ (* (sin u) (cos v)) (* (sin v) (cos w)) (* (sin w) (cos u)))
               (- thickness))))))

(define (gyroid-sheet period thickness)
  "A space-filling gyroid surface thickened to a sheet THICKNESS thick
around it (in units of its field, which ranges over about [-1.5, 1.5]);
PERIOD is a 3D vector of the lengths over which it repeats along x, y and z."
  (let ((p (->vec3 period "gyroid-sheet")) (tau (* 2 pi)))
    (lambda-shape (x y z)
      (let ((u (* x (/ tau (.x p)))) (v (* y (/ tau (.y p)))) (w (* z (/ tau (.z p)))))
        (- (abs (+ (* (sin u) (cos v)) (* (sin v) (cos w)) (* (sin w) (cos u))))
           (/ thickness 2))))))
