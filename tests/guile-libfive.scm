;;; guile-libfive.scm -- libfive compatibility: scripts written the way
;;; libfive Studio's examples are (settings, several top-level shapes,
;;; [x y z] vectors, #N variables, sequence, libfive's transforms and
;;; shapes) are evaluated by the script evaluator and rendered, and every
;;; image is compared with a double-precision reference: the same shapes
;;; written here as plain Scheme functions of (x y z), from libfive's
;;; definitions of each name (libfive/stdlib), evaluated at the sample
;;; points of the image.  A pixel may differ only where the reference field
;;; is within rounding of zero; the test names say how many do.

(use-modules (srfi srfi-64) (srfi srfi-1) (ice-9 match) (ice-9 format)
             (mpr stdlib))

(test-begin "guile-libfive")

(define tmp (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-libfive-"
                           (number->string (getpid))))
(mkdir tmp)

(define (write-script name text)
  (let ((file (string-append tmp "/" name)))
    (call-with-output-file file (lambda (port) (display text port)))
    file))

;;; ------------------------------------------------------------------
;;; The reference: libfive's definitions as functions of a point (doubles).

(define pi* 3.141592653589793)
(define (sq v) (* v v))
(define (len . vs) (sqrt (apply + (map sq vs))))

(define (f-union . fs) (lambda (x y z) (apply min (map (lambda (f) (f x y z)) fs))))
(define (f-intersection . fs) (lambda (x y z) (apply max (map (lambda (f) (f x y z)) fs))))
(define (f-inverse f) (lambda (x y z) (- (f x y z))))
(define (f-difference a . bs) (f-intersection a (f-inverse (apply f-union bs))))
(define (f-offset f o) (lambda (x y z) (- (f x y z) o)))
(define (f-shell f o) (f-difference f (f-offset f (- (abs o)))))   ; clearance a a -|o|
(define (f-remap f fx fy fz)
  (lambda (x y z) (f (fx x y z) (fy x y z) (fz x y z))))
(define (f-move f dx dy dz)
  (lambda (x y z) (f (- x dx) (- y dy) (- z dz))))

(define (f-sphere r cx cy cz)
  (lambda (x y z) (- (len (- x cx) (- y cy) (- z cz)) r)))
(define (f-circle r cx cy)
  (lambda (x y z) (- (len (- x cx) (- y cy)) r)))
(define (f-rectangle x0 y0 x1 y1)
  (lambda (x y z) (max (- x0 x) (- x x1) (- y0 y) (- y y1))))
(define (f-box x0 y0 z0 x1 y1 z1)
  (lambda (x y z) (max (- x0 x) (- x x1) (- y0 y) (- y y1) (- z0 z) (- z z1))))
(define (f-extrude f z0 z1)
  (lambda (x y z) (max (f x y z) (- z0 z) (- z z1))))
(define (f-rounded-rectangle x0 y0 x1 y1 r)
  ;; libfive: two rectangles and four corner discs
  (f-union (f-rectangle x0 (+ y0 r) x1 (- y1 r)) (f-rectangle (+ x0 r) y0 (- x1 r) y1)
           (f-circle r (+ x0 r) (+ y0 r)) (f-circle r (- x1 r) (- y1 r))
           (f-circle r (+ x0 r) (- y1 r)) (f-circle r (- x1 r) (+ y0 r))))
(define (f-half-plane ax ay bx by)
  (lambda (x y z) (- (* (- by ay) (- x ax)) (* (- bx ax) (- y ay)))))
(define (f-triangle ax ay bx by cx cy)
  ;; libfive: the union of both windings
  (f-union (f-intersection (f-half-plane ax ay bx by) (f-half-plane bx by cx cy)
                           (f-half-plane cx cy ax ay))
           (f-intersection (f-half-plane ax ay cx cy) (f-half-plane cx cy bx by)
                           (f-half-plane bx by ax ay))))
(define (f-cone-ang-z a h bx by bz)
  ;; libfive: max(-z, cos(a) r + sin(a) z - h), moved to the base
  (f-move (lambda (x y z) (max (- z) (- (+ (* (cos a) (len x y)) (* (sin a) z)) h))) bx by bz))
(define (f-cone-z r h bx by bz) (f-cone-ang-z (atan r h) h bx by bz))
(define (f-torus-z ro ri cx cy cz)
  (f-move (lambda (x y z) (- (len (- ro (len x y)) z) ri)) cx cy cz))
(define (f-gyroid px py pz t)
  (let ((tau (* 2 pi*)))
    (f-shell (lambda (x y z)
               (let ((u (/ (* x px) tau)) (v (/ (* y py) tau)) (w (/ (* z pz) tau)))
                 (+ (* (sin u) (cos v)) (* (sin v) (cos w)) (* (sin w) (cos u)))))
             (- t))))
(define (f-polygon r n cx cy)
  (let ((ap (* r (cos (/ pi* n)))))
    (f-move (apply f-intersection
                   (map (lambda (i)
                          (let ((a (/ (* 2 pi* i) n)))
                            ;; the half plane y - ap turned by a (libfive's rotate-z)
                            (lambda (x y z) (- (+ (* (- (sin a)) x) (* (cos a) y)) ap))))
                        (iota n)))
            cx cy 0)))

(define (f-rotate-x f a)
  (f-remap f (lambda (x y z) x)
           (lambda (x y z) (+ (* (cos a) y) (* (sin a) z)))
           (lambda (x y z) (+ (* (- (sin a)) y) (* (cos a) z)))))
(define (f-rotate-y f a)
  ;; libfive: (cos a x + sin a z, y, -sin a x + cos a z)
  (f-remap f (lambda (x y z) (+ (* (cos a) x) (* (sin a) z)))
           (lambda (x y z) y)
           (lambda (x y z) (+ (* (- (sin a)) x) (* (cos a) z)))))
(define (f-rotate-z f a cx cy)
  (f-move (f-remap (f-move f (- cx) (- cy) 0)
                   (lambda (x y z) (+ (* (cos a) x) (* (sin a) y)))
                   (lambda (x y z) (+ (* (- (sin a)) x) (* (cos a) y)))
                   (lambda (x y z) z))
          cx cy 0))
(define (f-scale-xyz f sx sy sz)
  (f-remap f (lambda (x y z) (/ x sx)) (lambda (x y z) (/ y sy)) (lambda (x y z) (/ z sz))))
(define (f-reflect-x f x0) (f-remap f (lambda (x y z) (- (* 2 x0) x)) (lambda (x y z) y) (lambda (x y z) z)))
(define (f-symmetric-y f) (f-remap f (lambda (x y z) x) (lambda (x y z) (abs y)) (lambda (x y z) z)))
(define (f-taper-x-y f bx by h s bs)
  (f-move (f-remap (f-move f (- bx) (- by) 0)
                   (lambda (x y z) (* x (/ h (+ (* s y) (* bs (- h y))))))
                   (lambda (x y z) y) (lambda (x y z) z))
          bx by 0))
(define (f-twirl-z f amount radius)
  ;; libfive's twirl-z about the origin: reflect-xz, twirl-x, reflect-xz
  (let* ((swap (lambda (g) (f-remap g (lambda (x y z) z) (lambda (x y z) y) (lambda (x y z) x))))
         (twirl-x (lambda (g)
                    (lambda (x y z)
                      (let* ((k (* amount (exp (- (/ (len x y z) radius)))))
                             (c (cos k)) (s (sin k)))
                        (g x (+ (* c y) (* s z)) (- (* c z) (* s y))))))))
    (swap (twirl-x (swap f)))))
(define (f-revolve-y f)
  (lambda (x y z) (min (f (len x z) y z) (f (- (len x z)) y z))))
(define (f-blend-expt-unit a b m)
  (let ((k (/ 2.75 (sq m))))
    (lambda (x y z) (/ (- (log (+ (exp (- (* k (a x y z)))) (exp (- (* k (b x y z))))))) k))))
(define (f-real-cbrt v) (if (< v 0) (- (expt (- v) 1/3)) (expt v 1/3)))

;;; ------------------------------------------------------------------
;;; Comparing an image with the reference

(define %near 1e-4)                     ; "within rounding of zero"

(define (sample lo hi i n) (+ lo (* (/ (+ i 0.5) n) (- hi lo))))

(define (compare-slice name shape ref bounds size z)
  ;; Render the slice at Z of SHAPE over BOUNDS and compare each pixel with
  ;; the sign of REF at its centre (row 0 is the top).
  (match bounds
    (((x0 . x1) (y0 . y1) . _)
     (let ((img (render-2d shape #:size size #:bounds bounds #:z z)))
       (let loop ((j 0) (i 0) (near 0) (bad 0) (inside 0))
         (cond
          ((= j size)
           (test-assert (format #f "~a, slice z = ~a: ~a of ~a pixels inside, ~a differ where |f| < ~a"
                                name z inside (* size size) near %near)
             (zero? bad))
           (when (positive? bad)
             (format #t "# ~a pixels differ from the reference away from the surface~%" bad))
           (+ inside 0))
          ((= i size) (loop (+ j 1) 0 near bad inside))
          (else
           (let* ((x (sample x0 x1 i size)) (y (sample y1 y0 j size))
                  (f (ref x y z))
                  (want (< f 0))
                  (got (= 255 (image-ref img i j))))
             (loop j (+ i 1)
                   (if (and (not (eq? want got)) (< (abs f) %near)) (+ near 1) near)
                   (if (and (not (eq? want got)) (>= (abs f) %near)) (+ bad 1) bad)
                   (if got (+ inside 1) inside))))))))))

(define (compare-depth name shape ref bounds size)
  ;; The 3D depth image (z index + 1 of the nearest filled voxel, 0 where
  ;; empty) against the reference scanned from the top; a pixel may differ
  ;; only if a voxel between the two depths is within rounding of zero.
  (match bounds
    (((x0 . x1) (y0 . y1) (z0 . z1))
     (let ((img (render-3d shape #:size size #:bounds bounds #:mode 'depth)))
       (define (zk k) (sample z0 z1 k size))
       (let loop ((j 0) (i 0) (near 0) (bad 0) (filled 0))
         (cond
          ((= j size)
           (test-assert (format #f "~a, 3D depth ~a^3: ~a pixels filled, ~a differ where |f| < ~a"
                                name size filled near %near)
             (zero? bad)))
          ((= i size) (loop (+ j 1) 0 near bad filled))
          (else
           (let* ((x (sample x0 x1 i size)) (y (sample y1 y0 j size))
                  (want (let scan ((k (- size 1)))
                          (cond ((< k 0) 0) ((< (ref x y (zk k)) 0) (+ k 1)) (else (scan (- k 1))))))
                  (got (image-ref img i j))
                  (lo (min want got)) (hi (max want got))
                  (first (max 0 (- lo 1)))
                  (close? (any (lambda (k) (< (abs (ref x y (zk k))) %near))
                               (iota (+ 1 (- (max first (- hi 1)) first)) first))))
             (loop j (+ i 1)
                   (if (and (not (= want got)) close?) (+ near 1) near)
                   (if (and (not (= want got)) (not close?)) (+ bad 1) bad)
                   (if (> got 0) (+ filled 1) filled))))))))))

(define* (check-script name text ref #:key (zs '(0)) (size 64) (depth #f) (shapes #f))
  (let* ((file (write-script name text))
         (script (load-scheme-script file))
         (shape (script-shape script))
         (bounds (or (script-bounds script) '((-1. . 1.) (-1. . 1.) (-1. . 1.)))))
    (when shapes
      (test-equal (string-append name ": top-level shapes") shapes (length (script-shapes script))))
    (let ((inside (map (lambda (z) (compare-slice name shape ref bounds size z)) zs)))
      (test-assert (string-append name ": the slices are not empty") (any positive? inside)))
    (when depth (compare-depth name shape ref bounds depth))
    script))

;;; ------------------------------------------------------------------
;;; Scripts in Studio's style

;; Several top-level shapes (Studio draws all; the image is their union),
;; settings last, [x y z] vectors, #N variables and sequence.
(define s1 (check-script "parts.io" "\
;; A bar turned about y, a ball, a plate with a hole: three shapes.
(define (bar) (box [-1 -0.2 -0.2] [1 0.2 0.2]))
(sequence (bar)
          (rotate-y #0.5)
          (move [0 0.9 0]))
(sphere #0.45 [0.6 -0.5 0.1])
(difference (rounded-rectangle [-1.6 -1.6] [-0.4 -0.6] 0.2)
            (circle 0.2 [-1 -1.1]))
(set-quality! 8)
(set-resolution! 16)
(set-bounds! [-2 -2 -2] [2 2 2])
"
  (f-union (f-move (f-rotate-y (f-box -1 -0.2 -0.2 1 0.2 0.2) 0.5) 0 0.9 0)
           (f-sphere 0.45 0.6 -0.5 0.1)
           (f-difference (f-rounded-rectangle -1.6 -1.6 -0.4 -0.6 0.2) (f-circle 0.2 -1 -1.1)))
  #:zs '(0 0.3 -0.15) #:depth 24 #:shapes 3))

(test-equal "parts.io: settings" '(((-2. . 2.) (-2. . 2.) (-2. . 2.)) 16 8)
  (list (script-bounds s1) (script-resolution s1) (script-quality s1)))

;; libfive's shapes whose definitions libmpr used to differ from.
(check-script "shapes.io" "\
(set-bounds! [-3 -3 -3] [3 3 3])
(triangle [-2.5 0.5] [-1.5 0.5] [-2 2.5])          ; clockwise or not, both windings
(triangle [-1 2.5] [0 0.5] [-1 0.5])
(cone-z 0.4 0.5 [1 1.5 -0.5])                       ; libfive's cone: apex at h / sin a
(cone-ang-z 0.6 0.3 [2.2 1.5 -0.5])
(shell (sphere 0.6 [-1.8 -1.5 0]) 0.15)
(intersection (gyroid [12 12 12] 0.4) (box [0 -2.9 -2] [2.9 -0.4 2]))
(torus-z 0.5 0.15 [-0.3 -0.8 0])
(polygon 0.5 5 [2.2 0.2])
"
  (f-union (f-triangle -2.5 0.5 -1.5 0.5 -2 2.5)
           (f-triangle -1 2.5 0 0.5 -1 0.5)
           (f-cone-z 0.4 0.5 1 1.5 -0.5)
           (f-cone-ang-z 0.6 0.3 2.2 1.5 -0.5)
           (f-shell (f-sphere 0.6 -1.8 -1.5 0) 0.15)
           (f-intersection (f-gyroid 12 12 12 0.4) (f-box 0 -2.9 -2 2.9 -0.4 2))
           (f-torus-z 0.5 0.15 -0.3 -0.8 0)
           (f-polygon 0.5 5 2.2 0.2))
  #:zs '(0 0.1 -0.2) #:size 96 #:depth 24 #:shapes 8)

;; Transforms, and what Studio's Scheme offers: define-shape, remap-shape in
;; both orders, {infix}, expt with a fraction, fold-shape, clamp, mix.
(check-script "transforms.io" "\
(define-shape (blob x y z) (- (+ (square x) (square (* 2 y)) (square z)) 0.3))
(define r {0.2 + 0.15})
(sequence (rectangle [-0.3 -0.5] [0.3 0.5])
          (taper-x-y [0 -0.5] 1 0.3)
          (extrude-z -0.2 0.2)
          (rotate-z 0.4 [0 0 0])
          (move [-1.5 1.2 0]))
(rotate-x (move blob [0 1 0]) -0.7)
(remap-shape (circle r) (x y z) (- x 1.2) (* 1.5 (- y 1.2)) z)
(remap-shape ((sphere 0.5) x y z) x (- y -1.3) (* 2 z))
(scale-xyz (reflect-x (sphere 0.4 [1 0 0]) 1.6) [1 0.8 1.2])
(symmetric-y (move (circle 0.25) [-0.2 -0.9 0]))
(twirl-z (box [-2.5 -2.5 -0.3] [-1.2 -1.5 0.3]) 1.5 1)
(revolve-y (circle 0.2 [0.6 -2]))
(blend (sphere 0.3 [2 -1.8 0]) (sphere 0.3 [2.4 -2.2 0]) 0.3)
(lambda-shape (x y z) (max (- (abs (expt (- x 2.6) 1/3)) (clamp (mix 0.4 0.8 0.5) 0 1))
                           (- (abs (- y 1)) 0.5)))
(fold-shape (circle 0.1 [-2.6 2.6]) (lambda (s i) (union s (move s [0.35 0]))) (iota 3))
(set-bounds! [-3 -3 -3] [3 3 3])
"
  (let ((blob (lambda (x y z) (- (+ (sq x) (sq (* 2 y)) (sq z)) 0.3)))
        (dot (f-circle 0.1 -2.6 2.6)))
    (f-union (f-move (f-rotate-z (f-extrude (f-taper-x-y (f-rectangle -0.3 -0.5 0.3 0.5) 0 -0.5 1 0.3 1)
                                            -0.2 0.2)
                                 0.4 0 0)
                     -1.5 1.2 0)
             (f-rotate-x (f-move blob 0 1 0) -0.7)
             (f-remap (f-circle 0.35 0 0) (lambda (x y z) (- x 1.2))
                      (lambda (x y z) (* 1.5 (- y 1.2))) (lambda (x y z) z))
             (f-remap (f-sphere 0.5 0 0 0) (lambda (x y z) x) (lambda (x y z) (+ y 1.3))
                      (lambda (x y z) (* 2 z)))
             (f-scale-xyz (f-reflect-x (f-sphere 0.4 1 0 0) 1.6) 1 0.8 1.2)
             (f-symmetric-y (f-circle 0.25 -0.2 -0.9))
             (f-twirl-z (f-box -2.5 -2.5 -0.3 -1.2 -1.5 0.3) 1.5 1)
             (f-revolve-y (f-circle 0.2 0.6 -2))
             (f-blend-expt-unit (f-sphere 0.3 2 -1.8 0) (f-sphere 0.3 2.4 -2.2 0) 0.3)
             (lambda (x y z) (max (- (abs (f-real-cbrt (- x 2.6))) 0.6) (- (abs (- y 1)) 0.5)))
             ;; fold-shape: s, s + s moved, and that again moved
             (let* ((a dot) (b (f-union a (f-move a 0.35 0 0))) (c (f-union b (f-move b 0.35 0 0))))
               (f-union c (f-move c 0.35 0 0)))))
  #:zs '(0 0.2) #:size 96 #:depth 24 #:shapes 11)

;; The same through mpr-render's evaluator: mpr-scm-to-vm sandboxed, the
;; settings in the header.
(let ((to-vm (getenv "MPR_SCM_TO_VM")))
  (if (not (and to-vm (file-exists? to-vm)))
      (tap-skip "parts.io through mpr-scm-to-vm" "MPR_SCM_TO_VM is not set")
      (let* ((out (string-append tmp "/parts.vm"))
             (status (system* to-vm "-o" out (string-append tmp "/parts.io"))))
        (test-assert "parts.io through mpr-scm-to-vm is the same union"
          (and (zero? status)
               ;; the same tree, or with #N variables (each read makes new
               ;; ones) the same text
               (or (shape-equal? (load-shape out) (script-shape s1))
                   (equal? (shape->string (load-shape out) 'vm)
                           (shape->string (script-shape s1) 'vm)))))
        (when (file-exists? out) (delete-file out)))))

(for-each (lambda (n) (let ((f (string-append tmp "/" n))) (when (file-exists? f) (delete-file f))))
          '("parts.io" "shapes.io" "transforms.io"))
(rmdir tmp)

(test-end "guile-libfive")
