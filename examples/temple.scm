;;; temple.scm -- a CSG-heavy architectural piece: a small Doric temple.
;;;
;;; Stepped platform, a peristyle of fluted columns with capitals, an
;;; entablature with triglyphs, pediments and a pitched roof over a walled
;;; cella with a doorway.  Built from boxes, cylinders, triangles and
;;; arrays; no blends, just unions, intersections and differences.

(define (slab x0 y0 z0 x1 y1 z1) (box (vec3 x0 y0 z0) (vec3 x1 y1 z1)))

;; Three steps.
(define steps
  (union (slab -0.9 -0.56 -0.62 0.9 0.56 -0.54)
         (slab -0.84 -0.5 -0.54 0.84 0.5 -0.46)
         (slab -0.78 -0.44 -0.46 0.78 0.44 -0.38)))

;; One column standing on the top step: a fluted shaft, a base ring and
;; a capital (echinus and abacus).
(define column-bottom -0.38)
(define column-top 0.16)
(define column
  (let* ((r 0.042)
         (shaft (cylinder-z r (- column-top column-bottom) (vec3 0 0 column-bottom)))
         (flute (cylinder-z 0.012 (- column-top column-bottom 0.06)
                            (vec3 r 0 (+ column-bottom 0.03))))
         (flutes (array-polar-z flute 10)))
    (union (difference shaft flutes)
           (torus-z r 0.012 (vec3 0 0 (+ column-bottom 0.012)))
           (right-cone-z 0.065 0.05 (vec3 0 0 (- column-top 0.05)))
           (slab -0.062 -0.062 (- column-top 0.01) 0.062 0.062 (+ column-top 0.02)))))

(define (columns-along from to n)
  ;; N columns evenly spaced from FROM to TO (2D points).
  (apply union
         (map (lambda (i)
                (let ((p (vec-lerp from to (/ i (- n 1)))))
                  (move column (vec3 (.x p) (.y p) 0))))
              (iota n))))

(define peristyle
  (union (columns-along #[-0.68 -0.34] #[0.68 -0.34] 6)
         (columns-along #[-0.68 0.34] #[0.68 0.34] 6)
         (columns-along #[-0.68 -0.136] #[-0.68 0.136] 2)
         (columns-along #[0.68 -0.136] #[0.68 0.136] 2)))

;; The cella: walls with a doorway at the front.
(define cella
  (difference (slab -0.5 -0.2 -0.38 0.5 0.22 0.18)
              (slab -0.46 -0.16 -0.4 0.46 0.18 0.2)
              (slab -0.09 -0.3 -0.38 0.09 -0.1 -0.02)))

;; Entablature: architrave, frieze with triglyphs, cornice.
(define architrave (slab -0.76 -0.42 0.18 0.76 0.42 0.24))
(define frieze
  (union (slab -0.74 -0.4 0.24 0.74 0.4 0.3)
         (array-x (slab -0.72 -0.425 0.245 -0.69 -0.4 0.295) 18 (/ 1.41 17))
         (array-x (slab -0.72 0.4 0.245 -0.69 0.425 0.295) 18 (/ 1.41 17))))
(define cornice (slab -0.8 -0.46 0.3 0.8 0.46 0.33))

;; Pediment and roof: a triangular prism along y, hollowed at the front and
;; back to leave the tympanum recessed.
(define (gable y0 y1 half-width rise)
  (let ((tri (triangle (vec2 (- half-width) 0.33) (vec2 half-width 0.33) (vec2 0 (+ 0.33 rise)))))
    (intersection (remap-shape (tri x y z) x z y)
                  (lambda-shape (x y z) (max (- y0 y) (- y y1))))))
(define roof
  (difference (gable -0.47 0.47 0.82 0.24)
              (gable -0.5 -0.43 0.7 0.17)
              (gable 0.43 0.5 0.7 0.17)))

(define temple
  (union steps peristyle cella architrave frieze cornice roof))

(rotate-x (rotate-z (move temple #[0 0 0.1]) 0.55) (- 0.42 (/ pi 2)))
