;;; bracket.scm -- a mechanical part: an angle bracket.
;;;
;;; Two plates joined with a round fillet, two triangular ribs, counterbored
;;; holes in the base and slotted holes in the wall; every edge is rounded.
;;; Render it with
;;;     mpr-render -3 examples/bracket.scm -o bracket.png  (or)
;;;     (show (load-shape "examples/bracket.scm"))          in mpr-repl
;;; The last expression turns the part (z up) into a three-quarter view for
;;; a camera looking down -z.

(define t 0.14)                                   ; plate thickness
(define edge 0.03)                                ; edge rounding

(define base (rounded-box-exact #[-0.8 -0.55 -0.5] (vec3 0.8 0.5 (+ -0.5 t)) edge))
(define wall (rounded-box-exact (vec3 -0.8 (- 0.5 t) -0.5) #[0.8 0.5 0.55] edge))

;; A rib is a triangle in the yz plane, thickened along x.
(define (rib x0)
  (let ((tri (triangle #[-0.3 -0.45] (vec2 (- 0.5 t) -0.45) (vec2 (- 0.5 t) 0.35))))
    (intersection (remap-shape (tri x y z) y z x)
                  (lambda-shape (x y z) (- (abs (- x x0)) 0.05)))))

(define body
  (round-union (round-union base wall 0.09)
               (union (rib -0.66) (rib 0.66))
               0.04))

;; Holes through the base, counterbored from the top.
(define (counterbored-hole x y)
  (union (cylinder-z 0.07 1 (vec3 x y -0.7))
         (cylinder-z 0.12 0.5 (vec3 x y (+ -0.5 (* 0.55 t))))))

;; Slots through the wall, along y.
(define (slot x z)
  (remap-shape ((capsule-2d (vec2 (- x 0.1) z) (vec2 (+ x 0.1) z) 0.065) x y z) x z y))

(define part
  (difference body
              (counterbored-hole -0.36 -0.18) (counterbored-hole 0.36 -0.18)
              (counterbored-hole 0 0.08)
              (slot -0.3 0.28) (slot 0.3 0.28)))

(rotate-x (rotate-z part 0.6) (- 0.55 (/ pi 2)))
