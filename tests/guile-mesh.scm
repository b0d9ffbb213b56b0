;;; guile-mesh.scm -- (mpr mesh): mesh returns closed, outward meshes of
;;; shapes; shape-save-mesh and shapes-save-mesh take libfive's arguments
;;; (resolution per unit length, bounds as pairs, quality) and write STL;
;;; mesh-save picks the format by extension; errors are mpr-errors or
;;; wrong-type-arg; mesh->image draws a mesh; every example script meshes
;;; closed and facing out.

(use-modules (srfi srfi-64) (srfi srfi-1) (ice-9 match) (ice-9 ftw) (rnrs bytevectors)
             (rnrs io ports) (mpr stdlib) (mpr mesh) (mpr kernel) (mpr script))

(test-begin "guile-mesh")

(define (edge-pairs-ok? tris)
  ;; Every directed edge once and its reverse once.
  (let ((h (make-hash-table)))
    (vector-for-each* (lambda (t)
                        (match t
                          (#(a b c)
                           (for-each (lambda (e) (hash-set! h e (+ 1 (hash-ref h e 0))))
                                     (list (cons a b) (cons b c) (cons c a))))))
                      tris)
    (hash-fold (lambda (e n ok) (and ok (= n 1) (= 1 (hash-ref h (cons (cdr e) (car e)) 0)))) #t h)))

(define (vector-for-each* f v)
  (do ((i 0 (+ i 1))) ((= i (vector-length v))) (f (vector-ref v i))))

(define (signed-volume verts tris)
  (let ((s 0.))
    (vector-for-each* (lambda (t)
                        (match t
                          (#(a b c)
                           (match (list (vector-ref verts a) (vector-ref verts b) (vector-ref verts c))
                             ((#(ax ay az) #(bx by bz) #(cx cy cz))
                              (set! s (+ s (/ (+ (* ax (- (* by cz) (* bz cy)))
                                                 (- (* ay (- (* bx cz) (* bz cx))))
                                                 (* az (- (* bx cy) (* by cx))))
                                              6))))))))
                      tris)
    s))

(test-group "mesh"
  (call-with-values (lambda () (mesh (sphere 0.7) #:resolution 24))
    (lambda (verts tris)
      (test-assert "vertices and triangles" (and (> (vector-length verts) 100) (> (vector-length tris) 100)))
      (test-assert "closed and consistently wound" (edge-pairs-ok? tris))
      (test-assert "volume of the sphere, facing out"
        (< (abs (- (signed-volume verts tris) (* 4/3 3.14159265 0.343))) 0.03))
      (test-assert "vertices on the sphere"
        (every (lambda (v) (match v (#(x y z) (< (abs (- (sqrt (+ (* x x) (* y y) (* z z))) 0.7)) 0.02))))
               (vector->list verts)))))
  (call-with-values (lambda () (mesh (sphere 0.7) #:resolution 24 #:adapt 0.3))
    (lambda (verts tris)
      (test-assert "adaptive: fewer triangles, still closed"
        (and (edge-pairs-ok? tris)
             (< (vector-length tris)
                (call-with-values (lambda () (mesh (sphere 0.7) #:resolution 24))
                  (lambda (v t) (vector-length t))))))))
  (call-with-values (lambda () (mesh (box #[-0.5 -0.5 -0.5] #[0.5 0.5 0.5]) #:bounds 1 #:resolution 10))
    (lambda (verts tris)
      (test-assert "a box keeps its corners"
        (every (lambda (c)
                 (any (lambda (v) (match v (#(x y z) (< (+ (abs (- x (car c))) (abs (- y (cadr c))) (abs (- z (caddr c)))) 1e-3))))
                      (vector->list verts)))
               '((-0.5 -0.5 -0.5) (0.5 0.5 0.5) (0.5 -0.5 0.5))))))
  (call-with-values (lambda () (mesh (sphere 0.2) #:bounds '((2 . 3) (2 . 3) (2 . 3)) #:resolution 8))
    (lambda (verts tris)
      (test-equal "nothing in the bounds: an empty mesh" '(0 0)
        (list (vector-length verts) (vector-length tris)))))
  (test-error "resolution must be positive" #t (mesh (sphere 1) #:resolution 0))
  (test-assert "a huge resolution is an mpr-error"
    (catch #t (lambda () (mesh (sphere 1) #:resolution 40000) #f)
      (lambda (key . args) (eq? key 'mpr-error))))
  (test-error "not a shape" #t (mesh 'banana)))

(define tmp (string-append (or (getenv "TMPDIR") "/tmp") "/guile-mesh-" (number->string (getpid))))

(define (file-bytes path) (call-with-input-file path get-bytevector-all #:binary #t))

(test-group "saving"
  (let ((f (string-append tmp "-a.stl")))
    (test-eq "shape-save-mesh returns #t" #t
      (shape-save-mesh (sphere 1) f 8 '((-2 . 2) (-2 . 2) (-2 . 2))))
    (let* ((bv (file-bytes f)) (n (bytevector-u32-ref bv 80 (endianness little))))
      ;; 8 cells per unit over 4 units: 32 cells a side.
      (test-assert "a binary STL" (and (> n 1000) (= (bytevector-length bv) (+ 84 (* 50 n))))))
    (delete-file f))
  (let ((f (string-append tmp "-b.stl")))
    (test-eq "shapes-save-mesh returns #t" #t
      (shapes-save-mesh (list (sphere 0.5 #[-1 0 0]) (sphere 0.5 #[1 0 0])) f 8
                        '((-2 . 2) (-2 . 2) (-2 . 2))))
    (let* ((bv (file-bytes f)) (n (bytevector-u32-ref bv 80 (endianness little))))
      (test-assert "both shapes in one file" (and (> n 500) (= (bytevector-length bv) (+ 84 (* 50 n))))))
    (test-eq "shapes-save-mesh takes libfive's quality" #t
      (shapes-save-mesh (list (sphere 0.5)) f 8 '((-1 . 1) (-1 . 1) (-1 . 1)) 3))
    (delete-file f))
  (let ((f (string-append tmp "-c.obj")))
    (mesh-save (sphere 0.5) f #:resolution 8)
    (test-assert "mesh-save writes OBJ by extension"
      (string-prefix? "# written by libmpr" (call-with-input-file f get-line)))
    (delete-file f))
  (test-assert "an unwritable path is an mpr-error"
    (catch #t (lambda () (shape-save-mesh (sphere 1) "/nonexistent-dir/x.stl" 4 '((-1 . 1) (-1 . 1) (-1 . 1))) #f)
      (lambda (key . args) (eq? key 'mpr-error)))))

(test-group "preview"
  (call-with-values (lambda () (mesh (sphere 0.7) #:resolution 16))
    (lambda (verts tris)
      (let ((img (mesh->image verts tris #:size 32)))
        (test-equal "a 32x32 gray image" '(32 32) (list (image-width img) (image-height img)))
        (test-assert "the sphere covers the middle, not the corner"
          (and (> (image-ref img 16 16) 0) (= (image-ref img 0 0) 0)))))))

;;; Every example script (examples/*.scm, less the driver that renders
;;; them) meshes closed and facing out, within its own bounds if it sets
;;; them.
(test-group "examples"
  (let* ((dir (string-append (or (getenv "top_srcdir") ".") "/examples"))
         (names (filter (lambda (n) (and (string-suffix? ".scm" n)
                                         (not (string=? n "render-examples.scm"))))
                        (or (false-if-exception (scandir dir)) '()))))
    (test-assert "there are examples" (pair? names))
    (for-each
     (lambda (name)
       (let* ((script (load-scheme-script (string-append dir "/" name)))
              (bounds (script-bounds script)))
         (call-with-values
             (lambda () (mesh (script-shape script) #:bounds (or bounds 1) #:resolution 48))
           (lambda (verts tris)
             (test-assert (string-append name ": meshed") (> (vector-length tris) 0))
             (test-assert (string-append name ": closed and consistently wound") (edge-pairs-ok? tris))
             (test-assert (string-append name ": no triangle repeats a vertex")
               (every (lambda (t) (match t (#(a b c) (not (or (= a b) (= b c) (= a c))))))
                      (vector->list tris)))
             (test-assert (string-append name ": facing out")
               (> (signed-volume verts tris) 0))))))
     (sort names string<?))))

(test-end "guile-mesh")
