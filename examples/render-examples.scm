;;; render-examples.scm -- render the examples to PNG files.
;;;
;;;     ./pre-inst-env guile examples/render-examples.scm [OUTDIR [SIZE]]
;;;
;;; writes OUTDIR/NAME.png (default doc/img, 512 pixels) for every example
;;; script beside this file: 2D shapes as masks, 3D ones shaded.

(use-modules (mpr stdlib) (ice-9 match) (ice-9 format))

(define here (dirname (current-filename)))

(define (render-example name outdir size)
  (let* ((shape (load-shape (string-append here "/" name ".scm")))
         (t0 (get-internal-real-time))
         (img (if (memq 'z (shape-variables shape))
                  (render-3d shape #:size size)
                  (render-2d shape #:size size)))
         (secs (/ (- (get-internal-real-time) t0) 1.0 internal-time-units-per-second))
         (file (string-append outdir "/" name ".png")))
    (image-write-png img file)
    (format #t "~a: ~a clauses, ~,2f s -> ~a~%" name (shape-clause-count shape) secs file)))

(match (command-line)
  ((_ . args)
   (let ((outdir (if (pair? args) (car args) (string-append here "/../doc/img")))
         (size (if (and (pair? args) (pair? (cdr args))) (string->number (cadr args)) 512)))
     (for-each (lambda (name) (render-example name outdir size))
               '("bracket" "hello-text" "blobby" "temple")))))
