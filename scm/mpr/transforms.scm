;;; (mpr transforms) -- moving, mirroring, scaling, rotating and deforming
;;; shapes, and repeating them in arrays.
;;;
;;; A transform of a shape is a remap of its coordinates: to move a shape by
;;; d, evaluate it at p - d.  Centers and offsets default to the origin.
;;; Angles are in radians.  Points may be vec2, vec3 or lists.

(define-module (mpr transforms)
  #:use-module (srfi srfi-1)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:use-module (mpr csg)
  #:export (move
            reflect-x reflect-y reflect-z reflect-xy reflect-yz reflect-xz
            reflect-plane
            symmetric-x symmetric-y symmetric-z symmetric-plane
            scale-x scale-y scale-z scale-xyz scale
            rotate-x rotate-y rotate-z rotate rotate-axis
            taper-x-y taper-xy-z shear-x-y
            repel repel-x repel-y repel-z repel-xy repel-yz repel-xz
            attract attract-x attract-y attract-z attract-xy attract-yz attract-xz
            revolve-y revolve-z
            twirl-x twirl-axis-x twirl-y twirl-axis-y twirl-z twirl-axis-z
            array-x array-xy array-xyz array-polar-z array-polar
            extrude-z))

(define origin (vec3 0 0 0))

(define (move shape offset)
  "SHAPE moved by OFFSET (a 2D or 3D vector)."
  (let ((d (->vec3 offset "move")))
    (remap-shape (shape x y z) (- x (.x d)) (- y (.y d)) (- z (.z d)))))

;;; Mirrors

(define* (reflect-x shape #:optional (x0 0))
  "SHAPE mirrored about the plane x = X0."
  (remap-shape (shape x y z) (- (* 2 x0) x) y z))

(define* (reflect-y shape #:optional (y0 0))
  "SHAPE mirrored about the plane y = Y0."
  (remap-shape (shape x y z) x (- (* 2 y0) y) z))

(define* (reflect-z shape #:optional (z0 0))
  "SHAPE mirrored about the plane z = Z0."
  (remap-shape (shape x y z) x y (- (* 2 z0) z)))

(define (reflect-xy shape)
  "SHAPE mirrored about the plane x = y (x and y swapped)."
  (remap-shape (shape x y z) y x z))

(define (reflect-yz shape)
  "SHAPE mirrored about the plane y = z (y and z swapped)."
  (remap-shape (shape x y z) x z y))

(define (reflect-xz shape)
  "SHAPE mirrored about the plane x = z (x and z swapped)."
  (remap-shape (shape x y z) z y x))

(define* (reflect-plane shape normal #:optional (point origin))
  "SHAPE mirrored about the plane through POINT with normal NORMAL (any
length)."
  (let* ((n (normalize (->vec3 normal "reflect-plane")))
         (c (->vec3 point "reflect-plane")))
    (remap-shape (shape x y z)
      (let ((d (* 2 (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n))))
        (- x (* d (.x n))))
      (let ((d (* 2 (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n))))
        (- y (* d (.y n))))
      (let ((d (* 2 (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n))))
        (- z (* d (.z n)))))))

(define (symmetric-x shape)
  "SHAPE clipped at x = 0, keeping the x > 0 half, and mirrored to x < 0."
  (remap-shape (shape x y z) (abs x) y z))

(define (symmetric-y shape)
  "SHAPE clipped at y = 0, keeping the y > 0 half, and mirrored to y < 0."
  (remap-shape (shape x y z) x (abs y) z))

(define (symmetric-z shape)
  "SHAPE clipped at z = 0, keeping the z > 0 half, and mirrored to z < 0."
  (remap-shape (shape x y z) x y (abs z)))

(define* (symmetric-plane shape normal #:optional (point origin))
  "SHAPE clipped at the plane through POINT with normal NORMAL, keeping the
side the normal points to, and mirrored to the other side."
  (let* ((n (normalize (->vec3 normal "symmetric-plane")))
         (c (->vec3 point "symmetric-plane")))
    (define (remap-with f)
      (remap-shape (shape x y z)
        (let* ((d (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n)))
          (f x (.x n) d))
        (let* ((d (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n)))
          (f y (.y n) d))
        (let* ((d (dot (vec3 (- x (.x c)) (- y (.y c)) (- z (.z c))) n)))
          (f z (.z n) d))))
    ;; p + (|d| - d) n: points behind the plane map to their mirror image.
    (remap-with (lambda (p n d) (+ p (* (- (abs d) d) n))))))

;;; Scaling.  The axis scales stretch space and the field with it; the
;;; uniform scale keeps a distance field a distance field.

(define* (scale-x shape sx #:optional (x0 0))
  "SHAPE stretched by SX along x about the plane x = X0."
  (remap-shape (shape x y z) (+ x0 (/ (- x x0) sx)) y z))

(define* (scale-y shape sy #:optional (y0 0))
  "SHAPE stretched by SY along y about the plane y = Y0."
  (remap-shape (shape x y z) x (+ y0 (/ (- y y0) sy)) z))

(define* (scale-z shape sz #:optional (z0 0))
  "SHAPE stretched by SZ along z about the plane z = Z0."
  (remap-shape (shape x y z) x y (+ z0 (/ (- z z0) sz))))

(define* (scale-xyz shape s #:optional (center origin))
  "SHAPE stretched by the components of the vector S about CENTER."
  (let ((s (->vec3 s "scale-xyz")) (c (->vec3 center "scale-xyz")))
    (remap-shape (shape x y z)
      (+ (.x c) (/ (- x (.x c)) (.x s)))
      (+ (.y c) (/ (- y (.y c)) (.y s)))
      (+ (.z c) (/ (- z (.z c)) (.z s))))))

(define* (scale shape s #:optional (center origin))
  "SHAPE scaled uniformly by the positive factor S about CENTER; the field
is scaled too, so a distance field stays one."
  (let ((c (->vec3 center "scale")))
    (* s (remap-shape (shape x y z)
           (+ (.x c) (/ (- x (.x c)) s))
           (+ (.y c) (/ (- y (.y c)) s))
           (+ (.z c) (/ (- z (.z c)) s))))))

;;; Rotations as libfive turns shapes: rotate-x and rotate-z counter-clockwise
;;; looking down the axis towards the origin, rotate-y the other way.

(define* (rotate-x shape angle #:optional (center origin))
  "SHAPE rotated by ANGLE about the x axis through CENTER."
  (let ((c (->vec3 center "rotate-x")) (ca (cos angle)) (sa (sin angle)))
    (move (remap-shape ((move shape (- c)) x y z)
            x
            (+ (* ca y) (* sa z))
            (- (* ca z) (* sa y)))
          c)))

(define* (rotate-y shape angle #:optional (center origin))
  "SHAPE rotated by ANGLE about the y axis through CENTER, the way libfive
turns it: the shape is sampled at (cos a x + sin a z, y, -sin a x + cos a z),
which turns it from z towards x (clockwise looking down the y axis, unlike
rotate-x and rotate-z; rotate-axis follows the right-hand rule)."
  (let ((c (->vec3 center "rotate-y")) (ca (cos angle)) (sa (sin angle)))
    (move (remap-shape ((move shape (- c)) x y z)
            (+ (* ca x) (* sa z))
            y
            (- (* ca z) (* sa x)))
          c)))

(define* (rotate-z shape angle #:optional (center origin))
  "SHAPE rotated by ANGLE about the z axis through CENTER."
  (let ((c (->vec3 center "rotate-z")) (ca (cos angle)) (sa (sin angle)))
    (move (remap-shape ((move shape (- c)) x y z)
            (+ (* ca x) (* sa y))
            (- (* ca y) (* sa x))
            z)
          c)))

(define rotate rotate-z)

(define* (rotate-axis shape angle axis #:optional (center origin))
  "SHAPE rotated by ANGLE about the line through CENTER along AXIS (any
length), counter-clockwise looking against AXIS."
  (let* ((k (normalize (->vec3 axis "rotate-axis")))
         (c (->vec3 center "rotate-axis"))
         ;; Rodrigues' rotation by -ANGLE maps a point back to where the
         ;; shape was sampled.
         (ca (cos angle)) (sa (- (sin angle))) (t (- 1 ca))
         (kx (.x k)) (ky (.y k)) (kz (.z k))
         (m (list (list (+ ca (* t kx kx)) (- (* t kx ky) (* sa kz)) (+ (* t kx kz) (* sa ky)))
                  (list (+ (* t ky kx) (* sa kz)) (+ ca (* t ky ky)) (- (* t ky kz) (* sa kx)))
                  (list (- (* t kz kx) (* sa ky)) (+ (* t kz ky) (* sa kx)) (+ ca (* t kz kz))))))
    (define (row r x y z) (+ (* (car r) x) (* (cadr r) y) (* (caddr r) z)))
    (move (remap-shape ((move shape (- c)) x y z)
            (row (car m) x y z) (row (cadr m) x y z) (row (caddr m) x y z))
          c)))

;;; Deformations

(define* (taper-x-y shape base h scale #:optional (base-scale 1))
  "SHAPE tapered along x as a function of y: its width is scaled by
BASE-SCALE at y = (.y BASE) and by SCALE at (.y BASE) + H, about x = (.x
BASE).  BASE is a 2D point (a z component is ignored)."
  (let ((b (vec3 (.x (->vec2 base "taper-x-y")) (.y (->vec2 base "taper-x-y")) 0)))
    (move (remap-shape ((move shape (- b)) x y z)
            (* x (/ h (+ (* scale y) (* base-scale (- h y)))))
            y z)
          b)))

(define* (taper-xy-z shape base height scale #:optional (base-scale 1))
  "SHAPE tapered in x and y as a function of z: scaled by BASE-SCALE at z =
(.z BASE) and by SCALE at (.z BASE) + HEIGHT, about the line through BASE."
  (let ((b (->vec3 base "taper-xy-z")))
    (move (remap-shape ((move shape (- b)) x y z)
            (* x (/ height (+ (* scale z) (* base-scale (- height z)))))
            (* y (/ height (+ (* scale z) (* base-scale (- height z)))))
            z)
          b)))

(define* (shear-x-y shape base height offset #:optional (base-offset 0))
  "SHAPE sheared along x as a function of y: moved by BASE-OFFSET at y =
(.y BASE) and by OFFSET at (.y BASE) + HEIGHT."
  (let ((b (->vec3 base "shear-x-y")))
    (remap-shape (shape x y z)
      (let ((f (/ (- y (.y b)) height)))
        (- x (* base-offset (- 1 f)) (* offset f)))
      y z)))

;; Attract and repel scale the coordinates measured from LOCUS, along the
;; selected axes, by 1 -/+ E exp(-r / RADIUS) where r is the distance from
;; LOCUS in those axes: the shape bulges towards (attract) or away from
;; (repel) the locus, most strongly near it.
(define (attract-repel shape locus radius exaggerate sign axes who)
  (let ((l (->vec3 locus who)))
    (move (remap-shape ((move shape (- l)) x y z)
            (let* ((r (sqrt (+ (if (memq 'x axes) (square x) 0)
                               (if (memq 'y axes) (square y) 0)
                               (if (memq 'z axes) (square z) 0))))
                   (k (+ 1 (* sign exaggerate (exp (- (/ r radius)))))))
              (if (memq 'x axes) (* x k) x))
            (let* ((r (sqrt (+ (if (memq 'x axes) (square x) 0)
                               (if (memq 'y axes) (square y) 0)
                               (if (memq 'z axes) (square z) 0))))
                   (k (+ 1 (* sign exaggerate (exp (- (/ r radius)))))))
              (if (memq 'y axes) (* y k) y))
            (let* ((r (sqrt (+ (if (memq 'x axes) (square x) 0)
                               (if (memq 'y axes) (square y) 0)
                               (if (memq 'z axes) (square z) 0))))
                   (k (+ 1 (* sign exaggerate (exp (- (/ r radius)))))))
              (if (memq 'z axes) (* z k) z)))
          l)))

(define-syntax-rule (define-attract-repel name sign axes doc)
  (define* (name shape locus radius #:optional (exaggerate 1))
    doc
    (attract-repel shape locus radius exaggerate sign 'axes (symbol->string 'name))))

(define-attract-repel repel -1 (x y z)
  "SHAPE pushed away from the point LOCUS within about RADIUS of it, by a
factor EXAGGERATE (at most 1 keeps it one-to-one).")
(define-attract-repel repel-x -1 (x)
  "SHAPE pushed away from the plane x = (.x LOCUS), within about RADIUS.")
(define-attract-repel repel-y -1 (y)
  "SHAPE pushed away from the plane y = (.y LOCUS), within about RADIUS.")
(define-attract-repel repel-z -1 (z)
  "SHAPE pushed away from the plane z = (.z LOCUS), within about RADIUS.")
(define-attract-repel repel-xy -1 (x y)
  "SHAPE pushed away from the line through LOCUS along z, within about RADIUS.")
(define-attract-repel repel-yz -1 (y z)
  "SHAPE pushed away from the line through LOCUS along x, within about RADIUS.")
(define-attract-repel repel-xz -1 (x z)
  "SHAPE pushed away from the line through LOCUS along y, within about RADIUS.")
(define-attract-repel attract 1 (x y z)
  "SHAPE pulled towards the point LOCUS within about RADIUS of it, by a
factor EXAGGERATE.")
(define-attract-repel attract-x 1 (x)
  "SHAPE pulled towards the plane x = (.x LOCUS), within about RADIUS.")
(define-attract-repel attract-y 1 (y)
  "SHAPE pulled towards the plane y = (.y LOCUS), within about RADIUS.")
(define-attract-repel attract-z 1 (z)
  "SHAPE pulled towards the plane z = (.z LOCUS), within about RADIUS.")
(define-attract-repel attract-xy 1 (x y)
  "SHAPE pulled towards the line through LOCUS along z, within about RADIUS.")
(define-attract-repel attract-yz 1 (y z)
  "SHAPE pulled towards the line through LOCUS along x, within about RADIUS.")
(define-attract-repel attract-xz 1 (x z)
  "SHAPE pulled towards the line through LOCUS along y, within about RADIUS.")

(define* (revolve-y shape #:optional (x0 0))
  "The solid swept by the 2D shape SHAPE (in the xy plane) turning about
the line x = X0 parallel to the y axis."
  (let ((c (vec3 x0 0 0)))
    (move (let ((s (move shape (- c))))
            (union (remap-shape (s x y z) (sqrt (+ (square x) (square z))) y z)
                   (remap-shape (s x y z) (- (sqrt (+ (square x) (square z)))) y z)))
          c)))

(define (revolve-z shape)
  "The solid swept by the 2D profile SHAPE, drawn in the xy plane with x as
the distance from the axis and y as the height, turning about the z axis."
  (remap-shape (shape x y z) (sqrt (+ (square x) (square y))) z 0))

;; A twirl rotates the yz plane about the x axis by AMOUNT e^(-r / RADIUS),
;; where r is the distance to CENTER (or to the axis through it, for the
;; -axis variants): strongest at the center, fading outwards.
(define (twirl-about-x shape amount radius center whole? who)
  (let ((c (->vec3 center who)))
    (move (remap-shape ((move shape (- c)) x y z)
            x
            (let* ((r (sqrt (+ (if whole? (square x) 0) (square y) (square z))))
                   (a (* amount (exp (- (/ r radius))))))
              (+ (* (cos a) y) (* (sin a) z)))
            (let* ((r (sqrt (+ (if whole? (square x) 0) (square y) (square z))))
                   (a (* amount (exp (- (/ r radius))))))
              (- (* (cos a) z) (* (sin a) y))))
          c)))

(define* (twirl-x shape amount radius #:optional (center origin))
  "SHAPE twisted about the x axis through CENTER by up to AMOUNT radians,
fading with the distance from CENTER over about RADIUS."
  (twirl-about-x shape amount radius center #t "twirl-x"))

(define* (twirl-axis-x shape amount radius #:optional (center origin))
  "SHAPE twisted about the x axis through CENTER by up to AMOUNT radians,
fading with the distance from that axis over about RADIUS."
  (twirl-about-x shape amount radius center #f "twirl-axis-x"))

(define* (twirl-y shape amount radius #:optional (center origin))
  "SHAPE twisted about the y axis through CENTER (see twirl-x)."
  (let ((c (->vec3 center "twirl-y")))
    (reflect-xy (twirl-x (reflect-xy shape) amount radius (vec3 (.y c) (.x c) (.z c))))))

(define* (twirl-axis-y shape amount radius #:optional (center origin))
  "SHAPE twisted about the y axis through CENTER (see twirl-axis-x)."
  (let ((c (->vec3 center "twirl-axis-y")))
    (reflect-xy (twirl-axis-x (reflect-xy shape) amount radius (vec3 (.y c) (.x c) (.z c))))))

(define* (twirl-z shape amount radius #:optional (center origin))
  "SHAPE twisted about the z axis through CENTER (see twirl-x)."
  (let ((c (->vec3 center "twirl-z")))
    (reflect-xz (twirl-x (reflect-xz shape) amount radius (vec3 (.z c) (.y c) (.x c))))))

(define* (twirl-axis-z shape amount radius #:optional (center origin))
  "SHAPE twisted about the z axis through CENTER (see twirl-axis-x)."
  (let ((c (->vec3 center "twirl-axis-z")))
    (reflect-xz (twirl-axis-x (reflect-xz shape) amount radius (vec3 (.z c) (.y c) (.x c))))))

;;; Arrays and extrusion

(define (count-arg n who)
  (unless (and (exact-integer? n) (> n 0))
    (scm-error 'wrong-type-arg who
               "Wrong type argument (expecting a positive integer count): ~s"
               (list n) (list n)))
  n)

(define (array-x shape nx dx)
  "NX copies of SHAPE, DX apart along x (the first where SHAPE is)."
  (count-arg nx "array-x")
  (apply union (map (lambda (i) (move shape (vec3 (* i dx) 0 0))) (iota nx))))

(define (array-xy shape nx ny delta)
  "An NX by NY grid of copies of SHAPE, spaced by the 2D vector DELTA."
  (let ((d (->vec3 delta "array-xy")))
    (count-arg ny "array-xy")
    (let ((row (array-x shape nx (.x d))))
      (apply union (map (lambda (j) (move row (vec3 0 (* j (.y d)) 0))) (iota ny))))))

(define (array-xyz shape nx ny nz delta)
  "An NX by NY by NZ grid of copies of SHAPE, spaced by the vector DELTA."
  (let ((d (->vec3 delta "array-xyz")))
    (count-arg nz "array-xyz")
    (let ((layer (array-xy shape nx ny d)))
      (apply union (map (lambda (k) (move layer (vec3 0 0 (* k (.z d))))) (iota nz))))))

(define* (array-polar-z shape n #:optional (center (vec2 0 0)))
  "N copies of SHAPE turned evenly about the z axis through CENTER."
  (count-arg n "array-polar-z")
  (let ((c (->vec3 center "array-polar-z")))
    (apply union (map (lambda (i) (rotate-z shape (/ (* 2 3.141592653589793 i) n) c))
                      (iota n)))))

(define array-polar array-polar-z)

(define (extrude-z shape zmin zmax)
  "The 2D SHAPE extruded into a solid between z = ZMIN and z = ZMAX."
  (lambda-shape (x y z) (max shape (- zmin z) (- z zmax))))
