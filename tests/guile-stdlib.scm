;;; guile-stdlib.scm -- the standard library: every shape, CSG operation and
;;; transform has the right sign at known inside and outside points; CSG
;;; identities hold; transforms move known points; vectors; docstrings.

(use-modules (srfi srfi-64) (srfi srfi-1) (ice-9 match) (ice-9 documentation)
             (oop goops)
             (mpr stdlib) (mpr script) (mpr repl))

(define (near? a b) (< (abs (- a b)) 1e-4))

;; (inside/outside NAME SHAPE (IN-POINT ...) (OUT-POINT ...)): the field is
;; negative at every IN-POINT and positive at every OUT-POINT.
(define (check-sign name shape ins outs)
  (test-assert (string-append name " is a shape") (shape? shape))
  (for-each (lambda (p)
              (test-assert (format #f "~a: inside at ~a" name p) (< (shape-eval shape p) 0)))
            ins)
  (for-each (lambda (p)
              (test-assert (format #f "~a: outside at ~a" name p) (> (shape-eval shape p) 0)))
            outs))

(define-syntax-rule (inside/outside name shape ins outs)
  (check-sign name shape 'ins 'outs))

(test-begin "guile-stdlib")

;;; ------------------------------------------------------------------
(test-group "vectors"
  (test-assert "#[x y] reads as a vec2" (vec2? #[1 2]))
  (test-assert "#[x y z] reads as a vec3" (vec3? #[1 2 3]))
  (test-equal "components are expressions" 3 (let ((a 1)) (.z #[a 2 (+ a 2)])))
  (test-equal "vec2 has z = 0" 0 (.z #[1 2]))
  (test-assert "addition" (equal? #[4 6] (+ #[1 2] #[3 4])))
  (test-assert "scalar product" (equal? #[2 4 6] (* 2 #[1 2 3])))
  (test-assert "division" (equal? #[1/2 1 3/2] (/ #[1 2 3] 2)))
  (test-assert "negation" (equal? #[-1 -2 -3] (- #[1 2 3])))
  (test-assert "mixed sizes" (equal? #[2 4 3] (+ #[1 2] #[1 2 3])))
  (test-equal "dot" 32 (dot #[1 2 3] #[4 5 6]))
  (test-assert "cross" (equal? #[0 0 1] (cross #[1 0 0] #[0 1 0])))
  (test-assert "norm" (near? (norm #[3 4]) 5))
  (test-assert "normalize" (near? (norm (normalize #[1 2 3])) 1))
  (test-assert "lists are points" (equal? #[1 2 0] (->vec3 '(1 2))))
  (test-assert "vec3 of a vec2 and z" (equal? #[1 2 5] (vec3 #[1 2] 5)))
  (test-equal "write" "#[1 2 3]" (with-output-to-string (lambda () (write #[1 2 3]))))
  (test-equal "display" "#[1 2]" (with-output-to-string (lambda () (display #[1 2]))))
  (test-assert "shape components" (shape? (.x (* (shape-x) #[1 2]))))
  (test-raises "not a point" 'wrong-type-arg (->vec3 "p"))
  (test-raises "vector arithmetic with a string" 'wrong-type-arg (+ #[1 2] "a")))

;;; ------------------------------------------------------------------
(test-group "2D shapes"
  (inside/outside "circle" (circle 1) ((0 0) (0.9 0)) ((1.1 0) (0 -1.2)))
  (inside/outside "circle centered" (circle 0.5 #[1 1]) ((1 1) (1.4 1)) ((0 0) (1.6 1)))
  (test-assert "circle is exact" (near? (shape-eval (circle 1) '(3 4)) 4))
  (inside/outside "ring" (ring 1 0.5) ((0.75 0) (0 -0.9)) ((0 0) (1.1 0)))
  (inside/outside "polygon" (polygon 1 6) ((0 0) (0.8 0)) ((0 0.95) (1.1 0)))
  (inside/outside "polygon centered" (polygon 0.5 3 #[2 0]) ((2 0)) ((0 0) (2 0.3)))
  (inside/outside "rectangle" (rectangle #[-1 -0.5] #[1 0.5]) ((0 0) (0.9 0.4)) ((0 0.6) (1.1 0)))
  (inside/outside "rounded-rectangle" (rounded-rectangle #[-1 -1] #[1 1] 0.3)
                  ((0 0) (0.9 0) (0.75 0.75)) ((0.95 0.95) (1.1 0)))
  (inside/outside "rectangle-exact" (rectangle-exact '(0 0) '(2 1)) ((1 0.5)) ((3 0.5) (1 -0.1)))
  (test-assert "rectangle-exact is exact at a corner"
    (near? (shape-eval (rectangle-exact '(0 0) '(2 1)) '(5 5)) 5))
  (inside/outside "rectangle-centered-exact" (rectangle-centered-exact #[2 1])
                  ((0 0) (0.9 0.4)) ((1.1 0) (0 0.6)))
  (inside/outside "rectangle-centered-exact off center" (rectangle-centered-exact #[2 1] #[5 5])
                  ((5 5)) ((0 0)))
  (inside/outside "triangle" (triangle #[0 0] #[1 0] #[0 1]) ((0.2 0.2)) ((0.6 0.6) (-0.1 0.5)))
  (inside/outside "triangle, clockwise" (triangle #[0 0] #[0 1] #[1 0]) ((0.2 0.2)) ((0.6 0.6)))
  (inside/outside "triangle, parametric corner"
                  (triangle #[0 0] (vec2 1 0) (vec2 0 (+ 1 (* 0 (shape-x)))))
                  ((0.2 0.2)) ((0.6 0.6)))
  (inside/outside "ellipse" (ellipse #[2 0.5]) ((1.9 0) (0 0.4)) ((0 0.6) (2.1 0)))
  (inside/outside "capsule-2d" (capsule-2d #[-1 0] #[1 0] 0.25)
                  ((0 0) (1.2 0) (0 0.2)) ((0 0.3) (1.3 0)))
  (test-assert "2D shapes do not depend on z" (equal? '(x y) (shape-variables (circle 1)))))

;;; ------------------------------------------------------------------
(test-group "3D shapes"
  (define a #[-1 -1 -1]) (define b #[1 1 1])
  (for-each
   (match-lambda
     ((name s)
      (inside/outside name s ((0 0 0) (0.9 0.9 0.9)) ((1.1 0 0) (0 0 -1.1)))))
   (list (list "box-mitered" (box-mitered a b))
         (list "box" (box a b))
         (list "cube" (cube a b))
         (list "box-exact" (box-exact a b))
         (list "box-mitered-centered" (box-mitered-centered #[2 2 2]))
         (list "box-centered" (box-centered #[2 2 2]))
         (list "cube-centered" (cube-centered #[2 2 2] #[0 0 0]))
         (list "box-exact-centered" (box-exact-centered #[2 2 2]))))
  (test-assert "box-exact is exact outside a corner"
    (near? (shape-eval (box-exact a b) '(2 2 2)) (sqrt 3)))
  (inside/outside "rounded-box" (rounded-box a b 0.5) ((0 0 0) (0.7 0.7 0)) ((0.95 0.95 0.95)))
  (inside/outside "rounded-cube" (rounded-cube a b 0.5) ((0 0 0)) ((0.95 0.95 0.95)))
  (inside/outside "rounded-box-exact" (rounded-box-exact a b 0.2)
                  ((0 0 0) (0.95 0 0)) ((0.97 0.97 0.97) (1.05 0 0)))
  (test-assert "rounded-box-exact is exact on a face"
    (near? (shape-eval (rounded-box-exact a b 0.2) '(1.5 0 0)) 0.5))
  (inside/outside "sphere" (sphere 1) ((0 0 0) (0 0 0.9)) ((0 0 1.1) (0.6 0.6 0.6)))
  (inside/outside "sphere centered" (sphere 0.5 #[1 2 3]) ((1 2 3)) ((0 0 0)))
  (inside/outside "ellipsoid" (ellipsoid #[1 2 0.5]) ((0 1.9 0) (0 0 0.45)) ((0 0 0.6) (1.1 0 0)))
  (inside/outside "capsule" (capsule #[0 0 -1] #[0 0 1] 0.3)
                  ((0 0 0) (0 0 1.25) (0.25 0 0)) ((0.35 0 0) (0 0 1.35)))
  (inside/outside "half-space" (half-space #[0 0 1]) ((0 0 -1) (5 5 -0.1)) ((0 0 0.1)))
  (inside/outside "half-space through a point" (half-space #[1 0 0] #[2 0 0]) ((1.9 0 0)) ((2.1 0 0)))
  (inside/outside "cylinder-z" (cylinder-z 0.5 2) ((0 0 1) (0.4 0 0.1)) ((0 0 -0.1) (0 0 2.1) (0.6 0 1)))
  (inside/outside "cylinder" (cylinder 0.5 2 #[1 0 -1]) ((1 0 0)) ((0 0 0)))
  ;; libfive's cones: the side is cos(a) r + sin(a) z = height, so cone-z
  ;; of radius 1 and height 2 has its apex at 2 / sin(atan 1/2) = sqrt 20
  ;; and a base of radius 2 / cos(atan 1/2) = sqrt 5.
  (inside/outside "cone-z" (cone-z 1 2) ((0 0 0.1) (0 0 4.4) (2.2 0 0.01))
                  ((0 0 4.6) (2.3 0 0.01) (0 0 -0.1)))
  (inside/outside "cone" (cone 1 2) ((0 0 4.4)) ((0 0 4.6)))
  (test-assert "cone-z apex is at height / sin(angle), as in libfive"
    (near? (shape-eval (cone-z 1 2) (list 0 0 (sqrt 20))) 0))
  (inside/outside "cone-ang-z" (cone-ang-z (/ pi 4) 1) ((0 0 1.3) (0.85 0 0.5))
                  ((0.95 0 0.5) (0 0 1.5)))
  (inside/outside "cone-ang" (cone-ang (/ pi 4) 1) ((0 0 1.3)) ((0 0 1.5)))
  (inside/outside "right-cone-z" (right-cone-z 1 2) ((0 0 0.1) (0 0 1.9) (0.4 0 1))
                  ((0 0 2.1) (0.6 0 1) (0 0 -0.1)))
  (test-assert "right-cone-z apex is at its height"
    (near? (shape-eval (right-cone-z 1 2) '(0 0 2)) 0))
  (inside/outside "pyramid-z" (pyramid-z #[-1 -1] #[1 1] 0 1)
                  ((0 0 0.5) (0.8 0.8 0.05)) ((0 0 1.05) (0.6 0.6 0.5) (0 0 -0.1)))
  (inside/outside "pyramid" (pyramid #[0 0] #[1 1] 0 1) ((0.5 0.5 0.5)) ((0.9 0.9 0.5)))
  (inside/outside "torus-z" (torus-z 1 0.25) ((1 0 0) (0 -1.2 0)) ((0 0 0) (1 0 0.3) (1.3 0 0)))
  (inside/outside "torus" (torus 1 0.25 #[0 0 1]) ((1 0 1)) ((1 0 0)))
  ;; libfive's gyroid: sin(x px/2pi) ..., the shell on the negative side.
  (define tau (* 2 pi))
  (inside/outside "gyroid" (gyroid (vec3 tau tau tau) 0.5) ((-0.1 0 0)) ((0.1 0 0) (-1 0 0)))
  (test-assert "gyroid repeats every 4 pi^2 / period"
    (near? (shape-eval (gyroid #[2 3 4] 0.3) '(0.1 0.3 0.7))
           (shape-eval (gyroid #[2 3 4] 0.3)
                       (list (+ 0.1 (/ (* tau tau) 2)) (+ 0.3 (/ (* tau tau) 3))
                             (+ 0.7 (/ (* tau tau) 4))))))
  (inside/outside "gyroid-sheet" (gyroid-sheet #[1 1 1] 0.5) ((0 0 0)) ((0.25 0 0)))
  (test-assert "gyroid-sheet repeats with its period"
    (near? (shape-eval (gyroid-sheet #[2 2 2] 0.3) '(0.1 0.3 0.7))
           (shape-eval (gyroid-sheet #[2 2 2] 0.3) '(2.1 2.3 2.7)))))

;;; ------------------------------------------------------------------
(test-group "CSG"
  (define a (sphere 1))
  (define b (sphere 1 #[1 0 0]))
  (test-assert "union of nothing is empty space" (= +inf.0 (shape-value (union))))
  (test-assert "intersection of nothing is everything" (= -inf.0 (shape-value (intersection))))
  (test-assert "union of one" (shape-equal? a (union a)))
  (test-assert "union is min" (shape-equal? (union a b) (min a b)))
  (test-assert "intersection is max" (shape-equal? (intersection a b) (max a b)))
  (test-assert "union of three" (shape-equal? (union a b (sphere 3)) (min (min a b) (sphere 3))))
  (test-assert "union with emptiness is the shape"
    (near? (shape-eval (union a (emptiness)) '(0.3 0 0)) (shape-eval a '(0.3 0 0))))
  (test-assert "inverse twice" (shape-equal? a (inverse (inverse a))))
  (test-assert "difference is intersection with the inverse"
    (shape-equal? (difference a b) (intersection a (inverse b))))
  (test-assert "difference of several" (shape-equal? (difference a b (sphere 2)) (difference a (union b (sphere 2)))))
  (test-assert "difference of none" (shape-equal? a (difference a)))
  (inside/outside "union" (union a b) ((-0.5 0 0) (1.5 0 0)) ((3 0 0) (-1.5 0 0)))
  (inside/outside "intersection" (intersection a b) ((0.5 0 0)) ((-0.5 0 0) (1.5 0 0)))
  (inside/outside "difference" (difference a b) ((-0.5 0 0)) ((0.5 0 0) (1.5 0 0)))
  (inside/outside "inverse" (inverse a) ((2 0 0)) ((0 0 0)))
  (test-equal "inverse is a negation" 'neg (shape-op (inverse a)))
  (inside/outside "offset grows" (offset a 0.5) ((1.4 0 0)) ((1.6 0 0)))
  (inside/outside "offset shrinks" (offset a -0.5) ((0.4 0 0)) ((0.6 0 0)))
  (inside/outside "clearance" (clearance (box #[-2 -2 -2] #[2 2 2]) a 0.2) ((1.5 1.5 0)) ((1.1 0 0) (0 0 0)))
  (inside/outside "shell" (shell a 0.1) ((0.95 0 0)) ((0 0 0) (1.05 0 0)))
  (inside/outside "shell, negative offset (libfive: the same inner shell)" (shell a -0.1)
                  ((0.95 0 0)) ((0 0 0) (1.05 0 0)))
  (inside/outside "outer shell" (shell (inverse a) 0.1) ((1.05 0 0)) ((0.95 0 0) (1.15 0 0)))
  (define c (sphere 1 #[2.2 0 0]))
  (for-each
   (match-lambda
     ((name s)
      ;; Blends fill the gap between two close spheres, keep both centers
      ;; inside and stay empty far away.
      (inside/outside name s ((0 0 0) (2.2 0 0) (1.1 0 0)) ((5 0 0) (1.1 1.5 0)))))
   (list (list "blend" (blend a c 0.75))
         (list "blend-expt" (blend-expt a c 4))
         (list "blend-expt-unit" (blend-expt-unit a c 0.75))
         (list "blend-rough" (blend-rough a c 0.8))
         (list "smooth-union" (smooth-union a c 0.8))
         (list "round-union" (round-union a c 0.5))
         (list "chamfer-union" (chamfer-union a c 0.5))))
  (test-assert "plain union leaves the gap" (> (shape-eval (union a c) '(1.1 0 0)) 0))
  (test-assert "smooth-union is the union far from both"
    (near? (shape-eval (smooth-union a c 0.2) '(-2 0 0)) (shape-eval (union a c) '(-2 0 0))))
  (for-each
   (match-lambda
     ((name s)
      (inside/outside name s ((0.5 0 0)) ((-0.5 0 0) (1.5 0 0) (0.5 0.95 0)))))
   (list (list "smooth-intersection" (smooth-intersection a b 0.3))
         (list "round-intersection" (round-intersection a b 0.2))
         (list "chamfer-intersection" (chamfer-intersection a b 0.2))))
  (for-each
   (match-lambda
     ((name s)
      (inside/outside name s ((-0.5 0 0)) ((0.5 0 0) (1.5 0 0) (0.05 0 0)))))
   (list (list "smooth-difference" (smooth-difference a b 0.3))
         (list "round-difference" (round-difference a b 0.2))
         (list "chamfer-difference" (chamfer-difference a b 0.2))
         (list "blend-difference" (blend-difference a b 0.3))))
  (inside/outside "blend-difference with offset" (blend-difference a b 0.3 0.2) ((-0.5 0 0)) ((-0.15 0 0)))
  (test-assert "morph 0 is a" (near? (shape-eval (morph a b 0) '(0.3 0.2 0)) (shape-eval a '(0.3 0.2 0))))
  (test-assert "morph 1 is b" (near? (shape-eval (morph a b 1) '(0.3 0.2 0)) (shape-eval b '(0.3 0.2 0))))
  (inside/outside "morph halfway" (morph a b 0.5) ((0.5 0 0)) ((-0.8 0 0) (1.8 0 0)))
  (inside/outside "loft" (loft (circle 1) (rectangle #[-0.3 -0.3] #[0.3 0.3]) 0 1)
                  ((0.8 0 0.05) (0.2 0.2 0.95)) ((0.8 0 0.95) (0 0 1.1) (0 0 -0.1)))
  (inside/outside "loft-between" (loft-between (circle 0.3) (circle 0.3 #[2 0]) #[0 0 0] #[2 0 1])
                  ((0 0 0.01) (2 0 0.99) (1 0 0.5)) ((2 0 0.01) (0 0 0.99)))
  (inside/outside "everything" (everything) ((0 0 0) (100 100 100)) ()))

;;; ------------------------------------------------------------------
(test-group "transforms"
  (define s (sphere 0.25))              ; a small ball at the origin
  (define p (sphere 0.25 #[1 0.5 0.2])) ; and one off the axes
  (define-syntax-rule (moves name shape ins outs) (inside/outside name shape ins outs))
  (moves "move" (move s #[1 2 3]) ((1 2 3)) ((0 0 0)))
  (moves "move 2D" (move (circle 0.25) #[1 2]) ((1 2 7)) ((0 0 0)))
  (moves "reflect-x" (reflect-x p) ((-1 0.5 0.2)) ((1 0.5 0.2)))
  (moves "reflect-x about x0" (reflect-x p 2) ((3 0.5 0.2)) ((1 0.5 0.2)))
  (moves "reflect-y" (reflect-y p) ((1 -0.5 0.2)) ((1 0.5 0.2)))
  (moves "reflect-y about y0" (reflect-y p 1) ((1 1.5 0.2)) ((1 0.5 0.2)))
  (moves "reflect-z" (reflect-z p) ((1 0.5 -0.2)) ((1 0.5 0.2)))
  (moves "reflect-z about z0" (reflect-z p 1) ((1 0.5 1.8)) ((1 0.5 0.2)))
  (moves "reflect-xy" (reflect-xy p) ((0.5 1 0.2)) ((1 0.5 0.2)))
  (moves "reflect-yz" (reflect-yz p) ((1 0.2 0.5)) ((1 0.5 0.2)))
  (moves "reflect-xz" (reflect-xz p) ((0.2 0.5 1)) ((1 0.5 0.2)))
  (moves "reflect-plane" (reflect-plane p #[0 0 1] #[0 0 1]) ((1 0.5 1.8)) ((1 0.5 0.2)))
  (moves "reflect-plane, diagonal" (reflect-plane (sphere 0.25 #[1 0 0]) #[1 -1 0]) ((0 1 0)) ((1 0 0)))
  (moves "symmetric-x" (symmetric-x p) ((1 0.5 0.2) (-1 0.5 0.2)) ((0 0.5 0.2)))
  (moves "symmetric-y" (symmetric-y p) ((1 0.5 0.2) (1 -0.5 0.2)) ((1 0 0.2)))
  (moves "symmetric-z" (symmetric-z p) ((1 0.5 0.2) (1 0.5 -0.2)) ((1 0.5 0.6)))
  (moves "symmetric-plane" (symmetric-plane p #[1 0 0] #[0.5 0 0])
         ((1 0.5 0.2) (0 0.5 0.2)) ((-1 0.5 0.2)))
  (moves "scale-x" (scale-x s 4) ((0.9 0 0)) ((0 0.3 0)))
  (moves "scale-x about x0" (scale-x (sphere 0.25 #[1 0 0]) 2 1) ((1.45 0 0)) ((1 0.3 0)))
  (moves "scale-y" (scale-y s 4) ((0 0.9 0)) ((0.3 0 0)))
  (moves "scale-z" (scale-z s 4) ((0 0 0.9)) ((0.3 0 0)))
  (moves "scale-xyz" (scale-xyz s #[4 1 2]) ((0.9 0 0) (0 0 0.45)) ((0 0.3 0)))
  (moves "scale-xyz about a center" (scale-xyz p #[2 2 2] #[1 0.5 0.2]) ((1.45 0.5 0.2)) ((1.6 0.5 0.2)))
  (moves "scale" (scale s 4) ((0.9 0 0) (0 0.9 0)) ((1.1 0 0)))
  (test-assert "scale keeps distances" (near? (shape-eval (scale s 4) '(2 0 0)) 1))
  (moves "scale about a center" (scale p 2 #[1 0.5 0.2]) ((1.45 0.5 0.2)) ((0 0 0)))
  (define q (sphere 0.25 #[1 0 0]))
  (moves "rotate-z" (rotate-z q (/ pi 2)) ((0 1 0)) ((1 0 0)))
  (moves "rotate" (rotate q pi) ((-1 0 0)) ((1 0 0)))
  (moves "rotate-z about a center" (rotate-z q (/ pi 2) #[1 1 0]) ((2 1 0)) ((1 0 0)))
  (moves "rotate-x" (rotate-x (sphere 0.25 #[0 1 0]) (/ pi 2)) ((0 0 1)) ((0 1 0) (0 0 -1)))
  ;; libfive's rotate-y samples at (cos a x + sin a z, y, -sin a x + cos a z):
  ;; a quarter turn takes the point (0 0 1) to (-1 0 0).
  (moves "rotate-y" (rotate-y (sphere 0.25 #[0 0 1]) (/ pi 2)) ((-1 0 0)) ((0 0 1) (1 0 0)))
  (moves "rotate-axis about z" (rotate-axis q (/ pi 2) #[0 0 1]) ((0 1 0)) ((1 0 0)))
  (moves "rotate-axis about (1,1,1)" (rotate-axis q (* 2/3 pi) #[1 1 1]) ((0 1 0)) ((1 0 0)))
  (test-assert "rotate-axis about z is rotate-z"
    (near? (shape-eval (rotate-axis p 0.7 #[0 0 3]) '(0.2 0.9 0.1))
           (shape-eval (rotate-z p 0.7) '(0.2 0.9 0.1))))
  (test-assert "rotate-axis about x is rotate-x"
    (near? (shape-eval (rotate-axis p 0.7 #[2 0 0]) '(0.2 0.9 0.1))
           (shape-eval (rotate-x p 0.7) '(0.2 0.9 0.1))))
  (test-assert "rotate-axis about y is rotate-y by the opposite angle"
    (near? (shape-eval (rotate-axis p 0.7 #[0 1 0]) '(0.2 0.9 0.1))
           (shape-eval (rotate-y p -0.7) '(0.2 0.9 0.1))))
  (define bar (rectangle #[-0.5 0] #[0.5 1]))
  (moves "taper-x-y" (taper-x-y bar #[0 0] 1 0.2) ((0.45 0.05) (0.05 0.95)) ((0.45 0.95)))
  (moves "taper-xy-z" (taper-xy-z (box #[-0.5 -0.5 0] #[0.5 0.5 1]) #[0 0 0] 1 0.2)
         ((0.45 0.45 0.05) (0.05 0.05 0.95)) ((0.45 0.45 0.95)))
  (moves "shear-x-y" (shear-x-y (rectangle #[-0.1 0] #[0.1 1]) #[0 0] 1 0.5)
         ((0 0.05) (0.5 0.95)) ((0 0.95) (0.5 0.05)))
  (define flat (half-space #[0 0 1]))    ; the plane z = 0, filled below
  (moves "repel pushes the surface away" (repel flat #[0 0 0.1] 0.5) ((0 0 -1)) ((0 0 -0.05) (0 0 0.05)))
  (moves "attract pulls the surface in" (attract flat #[0 0 0.2] 0.5) ((0 0 0.05)) ((0 0 0.4)))
  (for-each
   (match-lambda
     ((name f in out)
      (test-assert (string-append name " keeps the far field")
        (near? (shape-eval (f flat #[0 0 0.1] 0.1) '(5 5 -5)) -5))
      (test-assert (string-append name " deforms near the locus")
        (not (near? (shape-eval (f (sphere 0.5) #[0.6 0.1 0.1] 0.3) '(0.45 0.05 0.05))
                    (shape-eval (sphere 0.5) '(0.45 0.05 0.05)))))))
   (list (list "repel" repel #f #f) (list "repel-x" repel-x #f #f)
         (list "repel-y" repel-y #f #f) (list "repel-z" repel-z #f #f)
         (list "repel-xy" repel-xy #f #f) (list "repel-yz" repel-yz #f #f)
         (list "repel-xz" repel-xz #f #f)
         (list "attract" attract #f #f) (list "attract-x" attract-x #f #f)
         (list "attract-y" attract-y #f #f) (list "attract-z" attract-z #f #f)
         (list "attract-xy" attract-xy #f #f) (list "attract-yz" attract-yz #f #f)
         (list "attract-xz" attract-xz #f #f)))
  (moves "revolve-y" (revolve-y (circle 0.2 #[1 0])) ((1 0 0) (0 0 1) (-1 0 0)) ((0 0 0) (1 0.3 0)))
  (moves "revolve-y about x0" (revolve-y (circle 0.2 #[1 0]) 0.5) ((1 0 0) (0.5 0 0.5)) ((0.5 0 0)))
  (moves "revolve-z" (revolve-z (circle 0.2 #[1 0.5])) ((1 0 0.5) (0 -1 0.5)) ((0 0 0.5) (1 0 0)))
  (define ball (sphere 0.2 #[0.3 0.3 0.3]))   ; off every axis
  (for-each
   (match-lambda
     ((name f)
      (let ((t (f ball 1.5 0.5)))
        (test-assert (string-append name " twists near the center")
          (not (near? (shape-eval t '(0.3 0.3 0.3)) (shape-eval ball '(0.3 0.3 0.3)))))
        (test-assert (string-append name " leaves its axis in place")
          (near? (shape-eval t '(0 0 0)) (shape-eval ball '(0 0 0))))
        (test-assert (string-append name " fades far away")
          (< (abs (- (shape-eval (f (sphere 0.2 #[9 9 9]) 1.5 0.5) '(9 9 9)) -0.2)) 1e-3)))))
   (list (list "twirl-x" twirl-x) (list "twirl-axis-x" twirl-axis-x)
         (list "twirl-y" twirl-y) (list "twirl-axis-y" twirl-axis-y)
         (list "twirl-z" twirl-z) (list "twirl-axis-z" twirl-axis-z)))
  (define dot (circle 0.1))
  (moves "array-x" (array-x dot 3 0.5) ((0 0) (0.5 0) (1 0)) ((1.5 0) (0.25 0)))
  (moves "array-xy" (array-xy dot 2 3 #[0.5 0.4]) ((0.5 0.8) (0 0.4)) ((1 0) (0 1.2) (0.25 0)))
  (moves "array-xyz" (array-xyz s 2 2 2 #[1 1 1]) ((1 1 1) (0 1 0)) ((2 0 0) (0.5 0 0)))
  (moves "array-polar-z" (array-polar-z (circle 0.1 #[1 0]) 4)
         ((1 0) (0 1) (-1 0) (0 -1)) ((0.7 0.7) (0 0)))
  (moves "array-polar" (array-polar (circle 0.1 #[2 1]) 2 #[1 1]) ((2 1) (0 1)) ((1 2)))
  (moves "extrude-z" (extrude-z (circle 0.5) -1 1) ((0 0 0) (0.4 0 0.9)) ((0 0 1.1) (0.6 0 0)))
  (test-raises "array count must be an integer" 'wrong-type-arg (array-x dot 2.5 1))
  (test-raises "polygon needs three sides" 'wrong-type-arg (polygon 1 2))
  (test-raises "move by a string" 'wrong-type-arg (move s "up")))

;;; ------------------------------------------------------------------
(test-group "shapes take shapes as parameters"
  ;; A radius that grows with z: a cone made from a circle.
  (define cone* (circle (lambda-shape (x y z) (* 0.5 z))))
  (inside/outside "variable radius" cone* ((0.4 0 1)) ((0.6 0 1)))
  (test-raises "a string radius" 'wrong-type-arg (circle "big")))

;;; ------------------------------------------------------------------
(test-group "the terminal preview"
  ;; a bit1 mask draws as its gray8 twin does
  (let ((g (render-2d (circle 0.5) #:size '(24 16)))
        (b (render-2d (circle 0.5) #:size '(24 16) #:format 'bit1)))
    (test-equal "bit1 and gray8 masks preview alike"
      (with-output-to-string (lambda () (image->terminal g)))
      (with-output-to-string (lambda () (image->terminal b))))))

(test-group "docstrings"
  ;; Every procedure exported by the library is documented.
  (for-each
   (lambda (name)
     (module-for-each
      (lambda (sym var)
        (let ((v (and (variable-bound? var) (variable-ref var))))
          (when (and (procedure? v) (not (is-a? v <generic>)))
            (test-assert (format #f "~a ~a has a docstring" name sym)
              (let ((doc (object-documentation v)))
                (and (string? doc) (> (string-length doc) 10)))))))
      (resolve-interface name)))
   '((mpr kernel) (mpr vec) (mpr csg) (mpr transforms) (mpr shapes) (mpr text)
     (mpr util) (mpr script) (mpr repl))))

(test-end "guile-stdlib")
