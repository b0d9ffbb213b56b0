;;; guile-render.scm -- rendering from Scheme: render-2d and render-3d on
;;; every backend that can be opened (the CPU always), checked by pixel
;;; counts against the analytic areas and against the CPU; the C struct
;;; layouts of (mpr ffi) against the library's; PNG output; errors.

(use-modules (srfi srfi-64) (srfi srfi-1) (srfi srfi-11) (ice-9 match)
             (rnrs bytevectors) (rnrs io ports) (system foreign)
             (mpr ffi) (mpr stdlib))

(define pi* 3.141592653589793)
(define (within? a b tol) (<= (abs (- a b)) tol))

(test-begin "guile-render")

;;; ------------------------------------------------------------------
(test-group "struct layouts agree with libmpr"
  ;; The init functions memset the whole struct: the last byte they touch
  ;; in a buffer filled with #xAB is the end of the C struct.
  (define (written-size init)
    (let ((bv (make-bytevector 4096 #xAB)))
      (init (bytevector->pointer bv))
      (let loop ((i 4095)) (if (or (< i 0) (not (= #xAB (bytevector-u8-ref bv i)))) (+ i 1) (loop (- i 1))))))
  (test-equal "mpr_view" (sizeof %mpr-view-type)
    (written-size (lambda (p) (mpr-view-init p 1 2 3))))
  (test-equal "mpr_render_params" (sizeof %mpr-render-params-type)
    (written-size mpr-render-params-init))
  (test-equal "mpr_view fields" (list 4 5 6 -1.0 1.0 1.0)
    (let ((bv (make-bytevector (sizeof %mpr-view-type) 0)))
      (mpr-view-init (bytevector->pointer bv) 4 5 6)
      (match (parse-c-struct (bytevector->pointer bv) %mpr-view-type)
        ((w h d l0 l1 l2 u0 u1 u2 m00 . rest) (list w h d l0 u2 (list-ref rest 14))))))
  ;; A render zeroes the whole stats struct first.
  (let-values (((img stats) (render-2d (circle 0.5) #:size 16 #:stats #t)))
    (test-assert "mpr_stats: the render fills the counters"
      (and (= (assq-ref stats 'samples) 256) (> (assq-ref stats 'levels) 0))))
  (let* ((bv (make-bytevector 4096 #xAB))
         (params (make-c-struct %mpr-render-params-type (list 0 0 0 (bytevector->pointer bv) 0. 0. 0. %null-pointer %null-pointer 0)))
         (view (make-c-struct %mpr-view-type (append '(8 8 1) '(-1. -1. -1.) '(1. 1. 1.)
                                                     '(1. 0. 0. 0. 0. 1. 0. 0. 0. 0. 1. 0. 0. 0. 0. 1.))))
         (img (make-image 8 8 'gray8)))
    (call-with-backend 'cpu
      (lambda (be)
        (let ((out (bytevector-u8-ref bv (sizeof %mpr-stats-type))))
          (mpr-render-2d ((@@ (mpr kernel) backend-ptr) be)
                         ((@@ (mpr kernel) shape-tape) (circle 0.5) "test")
                         view params ((@@ (mpr kernel) image-struct) img))
          (test-assert "mpr_stats" (let loop ((i 4095))
                                     (if (not (= #xAB (bytevector-u8-ref bv i)))
                                         (= (+ i 1) (sizeof %mpr-stats-type))
                                         (loop (- i 1)))))
          (test-equal "nothing written past mpr_stats" #xAB out))))))

;;; ------------------------------------------------------------------
(define circle-area (* pi* 0.5 0.5 1/4))     ; the disc r = 0.5 in [-1, 1]^2
(define sphere-area (* pi* 0.6 0.6 1/4))     ; the ball r = 0.6 seen along -z

(define (backends)
  ;; Every compiled-in backend that opens here; the others are skipped.
  (filter-map
   (lambda (name)
     (with-exception-handler
      (lambda (e) (tap-skip (string-append "backend " name) (mpr-error-message e)) #f)
      (lambda () (open-backend name))
      #:unwind? #t))
   (backend-list)))

(define cpu-images
  (call-with-backend 'cpu
    (lambda (be)
      (list (render-2d (circle 0.5) #:size 128 #:backend be)
            (render-3d (sphere 0.6) #:size 64 #:backend be #:mode 'depth)))))

(for-each
 (lambda (be)
   (define name (backend-name be))
   (test-group (string-append "rendering on " name)
     (let ((mask (render-2d (circle 0.5) #:size 128 #:backend be)))
       (test-equal (string-append name ": 2D mask size") '(128 128) (list (image-width mask) (image-height mask)))
       (test-assert (string-append name ": disc area") (within? (image-coverage mask) circle-area 0.005))
       (test-equal (string-append name ": centre filled") 255 (image-ref mask 64 64))
       (test-equal (string-append name ": corner empty") 0 (image-ref mask 0 0))
       (test-equal (string-append name ": same pixels as the CPU")
         (image-bytevector (car cpu-images)) (image-bytevector mask)))
     ;; bit1 masks: the gray8 mask's pixels as bits (an odd width)
     (let ((g (render-2d (circle 0.5 #[0.1 0]) #:size '(37 20) #:backend be))
           (b (render-2d (circle 0.5 #[0.1 0]) #:size '(37 20) #:backend be #:format 'bit1)))
       (test-equal (string-append name ": bit1 mask: 5-byte rows") '(37 20 5 bit1)
         (list (image-width b) (image-height b) (image-stride b) (image-format b)))
       (test-assert (string-append name ": bit1 mask holds the gray8 mask's pixels")
         (let loop ((y 0) (x 0))
           (cond ((= y 20) #t)
                 ((= x 37) (loop (+ y 1) 0))
                 ((= (image-ref b x y) (quotient (image-ref g x y) 255)) (loop y (+ x 1)))
                 (else #f))))
       (test-equal (string-append name ": bit1 coverage") (image-coverage g) (image-coverage b)))
     ;; y grows upwards: row 0 is the top of the picture.
     (let ((top (render-2d (rectangle #[-1 0.5] #[1 1]) #:size 16 #:backend be)))
       (test-equal (string-append name ": row 0 is the top") '(255 0)
         (list (image-ref top 8 0) (image-ref top 8 15))))
     (let ((mask (render-2d (circle 0.5 #[3 3]) #:size 64 #:bounds '((2 . 4) (2 . 4)) #:backend be)))
       (test-assert (string-append name ": bounds") (within? (image-coverage mask) circle-area 0.01)))
     (let ((mask (render-2d (sphere 0.6) #:size 64 #:z 0.36 #:backend be)))
       (test-assert (string-append name ": 2D slice at z") ; radius 0.48 at z = 0.36
         (within? (image-coverage mask) (* pi* 0.48 0.48 1/4) 0.01)))
     (for-each
      (lambda (precision)
        (let ((img (with-exception-handler
                    (lambda (e)
                      (if (and (mpr-error? e) (eq? (mpr-error-status e) 'MPR_ERR_UNSUPPORTED))
                          (begin (tap-skip (format #f "~a: precision ~a" name precision)
                                           (mpr-error-message e))
                                 #f)
                          (raise-exception e)))
                    (lambda () (render-2d (circle 0.5) #:size 64 #:precision precision #:backend be))
                    #:unwind? #t)))
          (when img
            (test-assert (format #f "~a: precision ~a" name precision)
              (within? (image-coverage img) circle-area 0.01)))))
      '(sound fast f64))
     (test-equal (string-append name ": brute force gives the same mask")
       (image-bytevector (render-2d (circle 0.5) #:size 128 #:backend be))
       (image-bytevector (render-2d (circle 0.5) #:size 128 #:brute #t #:backend be)))
     (let ((shaded (render-3d (sphere 0.6) #:size 64 #:backend be))
           (depth (render-3d (sphere 0.6) #:size 64 #:mode 'depth #:backend be))
           (normals (render-3d (sphere 0.6) #:size 64 #:mode 'normals #:backend be))
           (rgb (render-3d (sphere 0.6) #:size 64 #:mode 'shaded-rgb #:backend be)))
       (test-equal (string-append name ": shaded is gray8") 'gray8 (image-format shaded))
       (test-assert (string-append name ": ball area") (within? (image-coverage shaded) sphere-area 0.01))
       (test-assert (string-append name ": lit centre") (> (image-ref shaded 32 32) 50))
       (test-equal (string-append name ": empty corner") 0 (image-ref shaded 0 0))
       (test-equal (string-append name ": depth is gray16") 'gray16 (image-format depth))
       (test-assert (string-append name ": depth of the ball's front") ; z = 0.6 of [-1, 1] in 64
         (within? (image-ref depth 32 32) 52 1))
       (test-assert (string-append name ": depth falls off to the rim")
         (> (image-ref depth 32 32) (image-ref depth 32 16) 0))
       (test-equal (string-append name ": depth matches the CPU")
         (image-bytevector (cadr cpu-images)) (image-bytevector depth))
       (test-assert (string-append name ": normal at the centre faces the viewer")
         (match (image-ref normals 32 32) ((r g b) (and (within? r 128 8) (within? g 128 8) (> b 245)))))
       (test-assert (string-append name ": rgb shading") (match (image-ref rgb 32 32) ((r g b) (> (+ r g b) 150)))))
     (let ((near (render-3d (sphere 0.5) #:size 64 #:perspective 0.3 #:backend be))
           (flat (render-3d (sphere 0.5) #:size 64 #:backend be)))
       (test-assert (string-append name ": perspective changes the picture")
         (not (equal? (image-bytevector near) (image-bytevector flat)))))
     (let ((tall (render-3d (box #[-0.2 -0.9 -0.2] #[0.2 0.9 0.2]) #:size '(32 64) #:backend be)))
       (test-equal (string-append name ": non-square sizes") '(32 64)
         (list (image-width tall) (image-height tall))))
     (close-backend be)))
 (backends))

;;; ------------------------------------------------------------------
(test-group "PNG files"
  (define file (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-render-test-"
                              (number->string (getpid)) ".png"))
  (for-each
   (lambda (img what)
     (image-write-png img file)
     (test-equal (string-append what " PNG signature") #vu8(#x89 80 78 71 13 10 26 10)
       (call-with-port (open-file file "rb") (lambda (p) (get-bytevector-n p 8))))
     (delete-file file))
   (list (render-2d (circle 0.5) #:size 32)
         (render-3d (sphere 0.5) #:size 32)
         (render-3d (sphere 0.5) #:size 32 #:mode 'depth)
         (render-3d (sphere 0.5) #:size 32 #:mode 'normals))
   '("gray8" "shaded" "gray16" "rgb8")))

;;; ------------------------------------------------------------------
(test-group "errors"
  (define c (circle 0.5))
  (test-raises "size zero" 'wrong-type-arg (render-2d c #:size 0))
  (test-raises "size as a string" 'wrong-type-arg (render-2d c #:size "big"))
  (test-raises "unknown precision" 'wrong-type-arg (render-2d c #:size 8 #:precision 'exact))
  (test-raises "unknown mode" 'wrong-type-arg (render-3d c #:size 8 #:mode 'wireframe))
  (test-raises "bad bounds" 'wrong-type-arg (render-2d c #:size 8 #:bounds "everywhere"))
  (test-raises "bad matrix" 'wrong-type-arg (render-3d c #:size 8 #:matrix '(1 2 3)))
  (test-raises "not a backend" 'wrong-type-arg (render-2d c #:size 8 #:backend 42))
  (test-raises "unknown backend" 'mpr-error (render-2d c #:size 8 #:backend 'abacus))
  (test-raises "a string for the shape" 'wrong-type-arg (render-2d "circle" #:size 8))
  (test-raises "inverted bounds" 'mpr-error
    (render-2d c #:size 8 #:bounds '((1 . -1) (-1 . 1))))
  (test-raises "too large" 'mpr-error (render-2d c #:size '(100000 1)))
  ;; A view over the limit fails before its image is allocated (65537^2
  ;; bytes would be 4 GB).
  (let* ((before (assq-ref (gc-stats) 'heap-total-allocated))
         (key (catch #t (lambda () (render-2d c #:size 65537) #f)
                (lambda (key . args) (cons key args))))
         (used (- (assq-ref (gc-stats) 'heap-total-allocated) before)))
    (test-assert "65537^2: MPR_ERR_LIMIT" (and (pair? key) (eq? (car key) 'mpr-error)
                                               (equal? (last key) '(MPR_ERR_LIMIT))))
    (test-assert (format #f "65537^2: fails before allocating the image (~a bytes allocated)" used)
      (< used 100000000)))
  (test-raises "3D: a depth over the limit" 'mpr-error (render-3d c #:size '(8 8 65536))))

(test-end "guile-render")
