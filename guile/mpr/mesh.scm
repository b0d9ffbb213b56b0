;;; (mpr mesh) -- triangle meshes of shapes: libmpr's mesher (mpr_mesh_build)
;;; for Scheme, with libfive's names for saving meshes.
;;;
;;;     (mesh (sphere 0.8) #:resolution 64)      ; => vertices, triangles
;;;     (shape-save-mesh (sphere 1) "ball.stl" 10 '((-2 . 2) (-2 . 2) (-2 . 2)))
;;;     (shapes-save-mesh (list a b) "ab.stl" 10 '((-2 . 2) (-2 . 2) (-2 . 2)))
;;;     (show-mesh (sphere 0.8))                 ; a preview in the terminal
;;;
;;; This module keeps its own foreign-function declarations (the raw layer
;;; of the rest is (mpr ffi)); meshes live in C only while a call runs, so
;;; nothing here needs a finalizer.

(define-module (mpr mesh)
  #:use-module (system foreign)
  #:use-module (rnrs bytevectors)
  #:use-module (srfi srfi-1)
  #:use-module (ice-9 match)
  #:use-module (oop goops)
  #:use-module (mpr ffi)
  #:use-module (mpr kernel)
  #:use-module (mpr repl)
  #:export (mesh mesh-save shape-save-mesh shapes-save-mesh
            mesh->image show-mesh))

;;; ------------------------------------------------------------------
;;; Foreign functions of mpr.h's "Meshes" section

(define-syntax-rule (define-mesh-foreign name ret cname (type ...))
  (define name
    (let ((proc #f))
      (lambda args
        (unless proc
          (set! proc (pointer->procedure ret (libmpr-pointer cname) (list type ...))))
        (apply proc args)))))

(define-mesh-foreign %mesh-build int "mpr_mesh_build" ('* '* '* '*))
(define-mesh-foreign %mesh-free void "mpr_mesh_free" ('*))
(define-mesh-foreign %mesh-append int "mpr_mesh_append" ('* '*))
(define-mesh-foreign %mesh-write int "mpr_mesh_write" ('* '* int))
(define-mesh-foreign %tape-compile int "mpr_tape_compile" ('* '*))
(define-mesh-foreign %tape-free void "mpr_tape_free" ('*))
(define-mesh-foreign %tree-parse int "mpr_tree_parse" ('* size_t int unsigned-int '*))
(define-mesh-foreign %tree-unref void "mpr_tree_unref" ('*))

;; typedef struct mpr_mesh_region { double lower[3], upper[3]; uint32_t resolution; }
(define %region-type (list double double double double double double uint32))
;; typedef struct mpr_mesh_options { unsigned threads; double feature_angle;
;;   double adapt_error; mpr_backend *backend; uint64_t max_bytes;
;;   progress fn; void *progress_user; mpr_mesh_stats *stats; }
(define %options-type (list unsigned-int double double '* uint64 '* '* '*))
;; typedef struct mpr_mesh { size_t vertex_count, triangle_count;
;;   float *vertices; uint32_t *triangles; }
(define %mesh-type (list size_t size_t '* '*))

(define MPR_MESH_AUTO 0)
(define MPR_MESH_STL 1)

(define (raise-status who st)
  ;; An mpr-error, as (mpr kernel) raises them.
  (scm-error 'mpr-error who "~a"
             (list (let ((m (pointer->string (mpr-errmsg))))
                     (if (string-null? m) (pointer->string (mpr-status-str st)) m)))
             (list (string->symbol (pointer->string (mpr-status-name st))))))

(define (bad-arg who pos obj expecting)
  (scm-error 'wrong-type-arg who
             "Wrong type argument in position ~a (expecting ~a): ~s"
             (list pos expecting obj) (list obj)))

;;; ------------------------------------------------------------------
;;; Shapes to tapes

(define (call-with-tape shape who proc)
  ;; Compiles SHAPE's tree into a tape for the length of (PROC tape).
  (let* ((tree (if (slot-exists? shape 'ptr) (slot-ref shape 'ptr) #f))
         (out (make-bytevector (sizeof '*) 0))
         (own-tree #f))
    (unless (pointer? tree)
      ;; Through the text form when the shape's tree is not at hand.
      (let* ((text (string->utf8 (shape->string shape 'vm)))
             (tb (make-bytevector (sizeof '*) 0))
             (st (%tree-parse (bytevector->pointer text) (bytevector-length text) 2 0
                              (bytevector->pointer tb))))
        (unless (zero? st) (raise-status who st))
        (set! tree (dereference-pointer (bytevector->pointer tb)))
        (set! own-tree #t)))
    (let ((st (%tape-compile tree (bytevector->pointer out))))
      (when own-tree (%tree-unref tree))
      (unless (zero? st) (raise-status who st))
      (let ((tape (dereference-pointer (bytevector->pointer out))))
        (dynamic-wind
          (lambda () #t)
          (lambda () (proc tape))
          (lambda () (%tape-free tape)))))))

;;; ------------------------------------------------------------------
;;; Bounds and options

(define (parse-mesh-bounds b who pos)
  ;; Lower and upper corners from ((x0 . x1) (y0 . y1) (z0 . z1)), the
  ;; same with two-element lists, (LOWER UPPER) of three reals each, or a
  ;; number R for [-R, R] on every axis.
  (define (num v) (if (real? v) (exact->inexact v) (bad-arg who pos b "bounds")))
  (define (pair-or-list? p) (and (pair? p) (or (real? (cdr p)) (and (pair? (cdr p)) (null? (cddr p))))))
  (define (hi p) (if (pair? (cdr p)) (cadr p) (cdr p)))
  (cond
   ((not b) (values '(-1. -1. -1.) '(1. 1. 1.)))
   ((real? b) (let ((r (abs (num b)))) (values (list (- r) (- r) (- r)) (list r r r))))
   ((and (list? b) (= (length b) 3) (every pair-or-list? b))
    (values (map (lambda (p) (num (car p))) b) (map (lambda (p) (num (hi p))) b)))
   ((and (list? b) (= (length b) 2) (every (lambda (c) (and (list? c) (= (length c) 3) (every real? c))) b))
    (values (map num (car b)) (map num (cadr b))))
   (else (bad-arg who pos b "bounds ((X0 . X1) (Y0 . Y1) (Z0 . Z1))"))))

(define (call-with-mesh shape who bounds resolution adapt angle threads proc)
  ;; Meshes SHAPE and calls (PROC mesh-pointer vertex-count triangle-count
  ;; vertices-pointer triangles-pointer); the mesh is freed afterwards.
  (let ((shape (ensure-shape shape who)))
    (unless (and (exact-integer? resolution) (> resolution 0))
      (bad-arg who 3 resolution "positive integer resolution (cells a side)"))
    (unless (and (real? adapt) (>= adapt 0)) (bad-arg who 4 adapt "adaptivity error >= 0 (cells)"))
    (unless (and (real? angle) (>= angle 0) (< angle 180)) (bad-arg who 5 angle "feature angle in [0, 180)"))
    (unless (and (exact-integer? threads) (>= threads 0)) (bad-arg who 6 threads "thread count >= 0"))
    (call-with-values (lambda () (parse-mesh-bounds bounds who 2))
      (lambda (lower upper)
        (let ((region (make-c-struct %region-type
                                     (append lower upper
                                             (list (min resolution #xffffffff)))))
              (opts (make-c-struct %options-type
                                   (list threads (exact->inexact angle) (exact->inexact adapt)
                                         %null-pointer 0 %null-pointer %null-pointer %null-pointer)))
              (out (make-bytevector (sizeof '*) 0)))
          (call-with-tape shape who
            (lambda (tape)
              (let ((st (%mesh-build tape region opts (bytevector->pointer out))))
                (unless (zero? st) (raise-status who st))
                (let ((m (dereference-pointer (bytevector->pointer out))))
                  (dynamic-wind
                    (lambda () #t)
                    (lambda ()
                      (match (parse-c-struct m %mesh-type)
                        ((nv nt verts tris) (proc m nv nt verts tris))))
                    (lambda () (%mesh-free m))))))))))))

;;; ------------------------------------------------------------------
;;; The user-facing procedures

(define* (mesh shape #:key (bounds #f) (resolution 128) (adapt 0) (feature-angle 30)
               (threads 0))
  "Mesh SHAPE: a closed triangle mesh of its surface within BOUNDS
(((X0 . X1) (Y0 . Y1) (Z0 . Z1)), (LOWER UPPER) or R for [-R, R]; default
[-1, 1] on each axis), RESOLUTION cells along the longest side.  ADAPT > 0
merges vertices where the error stays within ADAPT cells; creases sharper
than FEATURE-ANGLE degrees are kept.  Returns two values: a vector of
vertices, each #(x y z), and a vector of triangles, each #(i j k) of
0-based vertex indices, counter-clockwise seen from outside."
  (call-with-mesh shape "mesh" bounds resolution adapt feature-angle threads
    (lambda (m nv nt verts tris)
      (let ((vb (if (zero? nv) #vu8() (pointer->bytevector verts (* 12 nv))))
            (tb (if (zero? nt) #vu8() (pointer->bytevector tris (* 12 nt)))))
        (values
         (let ((v (make-vector nv)))
           (do ((i 0 (+ i 1))) ((= i nv) v)
             (vector-set! v i (vector (bytevector-ieee-single-native-ref vb (* 12 i))
                                      (bytevector-ieee-single-native-ref vb (+ (* 12 i) 4))
                                      (bytevector-ieee-single-native-ref vb (+ (* 12 i) 8))))))
         (let ((t (make-vector nt)))
           (do ((i 0 (+ i 1))) ((= i nt) t)
             (vector-set! t i (vector (bytevector-u32-native-ref tb (* 12 i))
                                      (bytevector-u32-native-ref tb (+ (* 12 i) 4))
                                      (bytevector-u32-native-ref tb (+ (* 12 i) 8)))))))))))

(define* (mesh-save shape filename #:key (bounds #f) (resolution 128) (adapt 0)
                    (feature-angle 30) (threads 0))
  "Mesh SHAPE as `mesh' does and write it to FILENAME: binary STL, OBJ or
binary PLY by its extension (.stl, .obj, .ply).  The file is written
atomically (a temporary file renamed over it)."
  (unless (string? filename) (bad-arg "mesh-save" 2 filename "string"))
  (call-with-mesh shape "mesh-save" bounds resolution adapt feature-angle threads
    (lambda (m . _)
      (let ((st (%mesh-write m (string->pointer filename) MPR_MESH_AUTO)))
        (unless (zero? st) (raise-status "mesh-save" st))
        *unspecified*))))

(define (libfive-resolution who resolution lower upper)
  ;; libfive's resolution is cells per unit length; ours, cells a side.
  (unless (and (real? resolution) (> resolution 0))
    (bad-arg who 3 resolution "positive resolution (cells per unit length)"))
  (max 1 (inexact->exact (ceiling (* resolution (apply max (map - upper lower)))))))

(define (format-of filename)
  ;; libfive writes STL whatever the name; .obj and .ply are honoured.
  (if (or (string-suffix-ci? ".obj" filename) (string-suffix-ci? ".ply" filename))
      MPR_MESH_AUTO
      MPR_MESH_STL))

(define (shape-save-mesh shape filename resolution bounds)
  "Save a mesh of SHAPE to FILENAME, as libfive's shape-save-mesh does:
RESOLUTION is in cells per unit length (libfive's `resolution'), BOUNDS a
list of pairs ((xmin . xmax) (ymin . ymax) (zmin . zmax)).  Binary STL
(or OBJ / PLY when FILENAME ends so).  Returns #t; raises an mpr-error on
failure."
  (unless (string? filename) (bad-arg "shape-save-mesh" 2 filename "string"))
  (call-with-values (lambda () (parse-mesh-bounds bounds "shape-save-mesh" 4))
    (lambda (lower upper)
      (let ((cells (libfive-resolution "shape-save-mesh" resolution lower upper)))
        (call-with-mesh shape "shape-save-mesh" (list lower upper) cells 0 30 0
          (lambda (m . _)
            (let ((st (%mesh-write m (string->pointer filename) (format-of filename))))
              (unless (zero? st) (raise-status "shape-save-mesh" st))
              #t)))))))

(define* (shapes-save-mesh shapes filename resolution bounds #:optional (quality 8))
  "Save meshes of the SHAPES (a list) to one file FILENAME, as libfive's
shapes-save-mesh does: RESOLUTION in cells per unit length, BOUNDS as for
shape-save-mesh, QUALITY q merges cells while their QEF error (summed
squared distances to the tangent planes, in world units) stays below
10^-q, libfive's meaning.  Returns #t; raises an mpr-error on failure."
  (unless (and (list? shapes) (every shape? shapes))
    (bad-arg "shapes-save-mesh" 1 shapes "list of shapes"))
  (unless (string? filename) (bad-arg "shapes-save-mesh" 2 filename "string"))
  (unless (real? quality) (bad-arg "shapes-save-mesh" 5 quality "real quality"))
  (call-with-values (lambda () (parse-mesh-bounds bounds "shapes-save-mesh" 4))
    (lambda (lower upper)
      (let* ((cells (libfive-resolution "shapes-save-mesh" resolution lower upper))
             (cell (/ (apply max (map - upper lower)) cells))
             ;; Our adapt_error is the root of the QEF error, in cells.
             (adapt (/ (sqrt (expt 10. (- quality))) cell))
             (acc (make-c-struct %mesh-type (list 0 0 %null-pointer %null-pointer))))
        (dynamic-wind
          (lambda () #t)
          (lambda ()
            (for-each
             (lambda (s)
               (call-with-mesh s "shapes-save-mesh" (list lower upper) cells adapt 30 0
                 (lambda (m . _)
                   (let ((st (%mesh-append acc m)))
                     (unless (zero? st) (raise-status "shapes-save-mesh" st))))))
             shapes)
            (let ((st (%mesh-write acc (string->pointer filename) (format-of filename))))
              (unless (zero? st) (raise-status "shapes-save-mesh" st))
              #t))
          (lambda ()
            ;; acc's arrays came from the library's allocator: free them
            ;; there (mpr_mesh_free would free acc itself, which is ours).
            (match (parse-c-struct acc %mesh-type)
              ((_ _ v t)
               (let ((free (pointer->procedure void (libmpr-pointer "mpr_free") '(*))))
                 (free v) (free t))))))))))

;;; ------------------------------------------------------------------
;;; Looking at meshes from the REPL

(define* (mesh->image vertices triangles #:key (size 256) (yaw 0.6) (pitch 0.5))
  "A gray8 image of the mesh VERTICES, TRIANGLES (as `mesh' returns them)
seen from the direction YAW, PITCH (radians): flat-shaded triangles, a
depth buffer, the mesh scaled to fit SIZE x SIZE pixels."
  (let* ((img (make-image size size 'gray8))
         (bv (image-bytevector img))
         (depth (make-vector (* size size) -inf.0))
         (nv (vector-length vertices))
         (cy (cos yaw)) (sy (sin yaw)) (cp (cos pitch)) (sp (sin pitch))
         (proj (make-vector nv #f)))
    ;; Rotate about y, then x; fit the result to the image.
    (do ((i 0 (+ i 1))) ((= i nv))
      (match (vector-ref vertices i)
        (#(x y z)
         (let* ((x1 (+ (* cy x) (* sy z))) (z1 (- (* cy z) (* sy x)))
                (y2 (- (* cp y) (* sp z1))) (z2 (+ (* sp y) (* cp z1))))
           (vector-set! proj i (vector x1 y2 z2))))))
    (let* ((xs (map (lambda (p) (vector-ref p 0)) (vector->list proj)))
           (ys (map (lambda (p) (vector-ref p 1)) (vector->list proj)))
           (x0 (if (null? xs) -1 (apply min xs))) (x1 (if (null? xs) 1 (apply max xs)))
           (y0 (if (null? ys) -1 (apply min ys))) (y1 (if (null? ys) 1 (apply max ys)))
           (scale (/ (* 0.9 size) (max 1e-9 (- x1 x0) (- y1 y0))))
           (cx (/ (+ x0 x1) 2)) (cyy (/ (+ y0 y1) 2)))
      (define (screen p)
        (vector (+ (/ size 2) (* scale (- (vector-ref p 0) cx)))
                (- (/ size 2) (* scale (- (vector-ref p 1) cyy)))
                (* scale (vector-ref p 2))))
      (do ((ti 0 (+ ti 1))) ((= ti (vector-length triangles)))
         (match (vector-ref triangles ti)
           (#(i j k)
            (let* ((a (screen (vector-ref proj i))) (b (screen (vector-ref proj j)))
                   (c (screen (vector-ref proj k)))
                   (ux (- (vector-ref b 0) (vector-ref a 0))) (uy (- (vector-ref b 1) (vector-ref a 1)))
                   (uz (- (vector-ref b 2) (vector-ref a 2)))
                   (vx (- (vector-ref c 0) (vector-ref a 0))) (vy (- (vector-ref c 1) (vector-ref a 1)))
                   (vz (- (vector-ref c 2) (vector-ref a 2)))
                   (nx (- (* uy vz) (* uz vy))) (ny (- (* uz vx) (* ux vz))) (nz (- (* ux vy) (* uy vx)))
                   (nl (sqrt (+ (* nx nx) (* ny ny) (* nz nz))))
                   (den (- (* ux vy) (* uy vx))))
              (unless (or (zero? nl) (zero? den))
                (let ((shade (inexact->exact (round (* 255 (+ 0.15 (* 0.85 (abs (/ nz nl))))))))
                      (xa (max 0 (inexact->exact (floor (min (vector-ref a 0) (vector-ref b 0) (vector-ref c 0))))))
                      (xb (min (- size 1) (inexact->exact (ceiling (max (vector-ref a 0) (vector-ref b 0) (vector-ref c 0))))))
                      (ya (max 0 (inexact->exact (floor (min (vector-ref a 1) (vector-ref b 1) (vector-ref c 1))))))
                      (yb (min (- size 1) (inexact->exact (ceiling (max (vector-ref a 1) (vector-ref b 1) (vector-ref c 1)))))))
                  (do ((py ya (+ py 1))) ((> py yb))
                    (do ((px xa (+ px 1))) ((> px xb))
                      ;; Barycentric coordinates of the pixel centre.
                      (let* ((qx (- (+ px 0.5) (vector-ref a 0))) (qy (- (+ py 0.5) (vector-ref a 1)))
                             (s (/ (- (* qx vy) (* qy vx)) den))
                             (r (/ (- (* ux qy) (* uy qx)) den)))
                        (when (and (>= s 0) (>= r 0) (<= (+ s r) 1))
                          (let ((z (+ (vector-ref a 2) (* s uz) (* r vz)))
                                (o (+ (* py size) px)))
                            (when (> z (vector-ref depth o))
                              (vector-set! depth o z)
                              (bytevector-u8-set! bv o (min 255 shade))))))))))))))
      img)))

(define* (show-mesh shape #:optional file #:key (bounds #f) (resolution 64) (adapt 0.1)
                    (size #f) (yaw 0.6) (pitch 0.5) (color #t))
  "Mesh SHAPE and show the mesh: in the terminal (as (mpr repl)'s show
draws images; COLOR #f draws glyphs only), or written to the PNG FILE.
Prints the vertex and triangle counts.  The other arguments are those of
`mesh' and `mesh->image'."
  (call-with-values
      (lambda () (mesh shape #:bounds bounds #:resolution resolution #:adapt adapt))
    (lambda (vertices triangles)
      (let* ((size (or size
                       (if file 512
                           (match (terminal-size)
                             ((cols lines) (max 8 (min cols (* 2 (- lines 4)))))))))
             (img (mesh->image vertices triangles #:size size #:yaw yaw #:pitch pitch)))
        (format #t ";; ~a vertices, ~a triangles~%" (vector-length vertices) (vector-length triangles))
        (if file
            (image-write-png img file)
            (image->terminal img (current-output-port) #:color color))))))
