;;; (mpr repl) -- looking at shapes from the REPL.
;;;
;;;     (show (sphere 0.8))             ; a shaded preview in the terminal
;;;     (show (circle 0.5))             ; 2D shapes show as a filled mask
;;;     (show (text "Hi") "hi.png")     ; or write a PNG instead
;;;     (set-bounds! [-2 -2 -2] [2 2 2]) ; Studio's bounds, for every show after
;;;
;;; Terminal previews draw two pixels per character cell with the Unicode
;;; half blocks (U+2580 and friends) and 256-colour grays, sized to the
;;; terminal: COLUMNS and LINES if set, else what `stty size` says, else
;;; 80x24.  A shape that does not depend on z is shown as its z = 0 slice,
;;; others as a shaded 3D render seen along -z.

(define-module (mpr repl)
  #:use-module (ice-9 match)
  #:use-module (ice-9 popen)
  #:use-module (ice-9 rdelim)
  #:use-module (rnrs bytevectors)
  #:use-module (mpr kernel)
  #:use-module (mpr script)
  #:export (show image->terminal terminal-size
            repl-banner repl-example repl-load))

(define repl-example
  ;; The example the banner suggests; tests render it.
  "(show (text \"Hi\" #[-0.45 -0.5]) \"hi.png\")")

(define (repl-banner)
  "The lines mpr-repl greets an interactive session with."
  (format #f "libmpr ~a: (mpr stdlib) and (mpr repl) are loaded.\n\
Try (show (sphere 0.8)) or ~a.\n\n" (mpr-library-version) repl-example))

(define (repl-load file)
  "Load the file FILE into the current module, as mpr-repl does with the
files it is given: a script (.scm, or libfive Studio's .io) is evaluated as
a trusted script (libfive's reader, Studio's settings; its definitions stay)
and its script record is bound to `script'; other files are loaded with
load.  A relative FILE is relative to the current directory."
  (let ((path (if (absolute-file-name? file) file (string-append (getcwd) "/" file))))
    (if (or (string-suffix-ci? ".scm" file) (string-suffix-ci? ".io" file))
        (let* ((s (load-scheme-script path #:trusted? #t #:module (current-module)
                                      #:settings (current-script-settings)))
               (n (length (script-shapes s))))
          (module-define! (current-module) 'script s)
          (format #t ";; ~a: ~a shape~a; (show (script-shape script)) draws ~a~%"
                  file n (if (= n 1) "" "s") (if (= n 1) "it" "their union")))
        (primitive-load path))))

(define (env-number name)
  (let ((v (getenv name)))
    (and v (let ((n (string->number v))) (and (exact-integer? n) (> n 0) n)))))

(define (stty-size)
  ;; (ROWS COLS) from stty on the controlling terminal, or #f.
  (catch #t
    (lambda ()
      (let* ((port (open-input-pipe "stty size < /dev/tty 2>/dev/null"))
             (line (read-line port)))
        (close-pipe port)
        (and (string? line)
             (match (map string->number (string-tokenize line))
               (((? exact-integer? rows) (? exact-integer? cols))
                (and (> rows 0) (> cols 0) (list rows cols)))
               (_ #f)))))
    (lambda _ #f)))

(define (terminal-size)
  "The size of the terminal as (COLUMNS LINES): from the environment
variables COLUMNS and LINES, else from stty, else (80 24)."
  (let ((cols (env-number "COLUMNS")) (lines (env-number "LINES")))
    (if (and cols lines)
        (list cols lines)
        (match (stty-size)
          ((rows c) (list (or cols c) (or lines rows)))
          (#f (list (or cols 80) (or lines 24)))))))

(define (gray-level img x y)
  ;; The brightness 0-255 of a pixel of a gray8, gray16, rgb8 or bit1 image.
  (match (image-ref img x y)
    ((r g b) (quotient (+ r g g b) 4))
    (v (if (memq (image-format img) '(gray16 bit1)) (if (zero? v) 0 255) v))))

(define (gray->ansi v)
  ;; The nearest colour of the 256-colour palette: black, the gray ramp
  ;; 232-255, or white.
  (cond ((< v 4) 16)
        ((> v 246) 231)
        (else (+ 232 (min 23 (quotient (- v 4) 10))))))

(define* (image->terminal img #:optional (port (current-output-port)) #:key (color #t))
  "Draw the image IMG on PORT, two rows of pixels per line of half blocks.
With COLOR #f, only the glyphs are used (each pixel on or off)."
  (let ((w (image-width img)) (h (image-height img)))
    (do ((y 0 (+ y 2))) ((>= y h))
      (let loop ((x 0) (fg #f) (bg #f))
        (when (< x w)
          (let ((top (gray-level img x y))
                (bottom (if (< (+ y 1) h) (gray-level img x (+ y 1)) 0)))
            (if color
                (let ((f (gray->ansi top)) (b (gray->ansi bottom)))
                  ;; Colours are only sent when they change.
                  (unless (eqv? f fg) (format port "\x1b[38;5;~am" f))
                  (unless (eqv? b bg) (format port "\x1b[48;5;~am" b))
                  (display "\u2580" port)
                  (loop (+ x 1) f b))
                (begin
                  (display (match (list (> top 127) (> bottom 127))
                             ((#t #t) "\u2588") ((#t #f) "\u2580")
                             ((#f #t) "\u2584") ((#f #f) " "))
                           port)
                  (loop (+ x 1) #f #f))))))
      (when color (display "\x1b[0m" port))
      (newline port))))

(define (flat? shape)
  (not (memq 'z (shape-variables shape))))

(define* (show shape #:optional file
               #:key (mode 'auto) (size #f) (bounds #f) (color #t)
               (backend 'cpu) (precision 'sound) (vars '()))
  "Show SHAPE: in the terminal, or written to the PNG FILE when given.
MODE is 2d (the z = 0 slice), 3d (shaded), or auto (2d when SHAPE does not
depend on z).  SIZE is the image size in pixels (default: fit the terminal,
or 512 for a file); BOUNDS as for render-2d, default the bounds of the last
set-bounds! (at the prompt or in a loaded script), else [-1, 1] on each
axis.  COLOR #f draws the terminal preview without colours.  VARS binds
free variables, as shape-bind does: (show s #:vars `((,r . 0.3))) draws S
again with a new value at once, without compiling it again."
  (let* ((shape (ensure-shape shape "show"))
         (bounds (or bounds (settings-bounds (current-script-settings))))
         (mode (if (eq? mode 'auto) (if (flat? shape) '2d '3d) mode))
         (size (or size
                   (if file
                       512
                       (match (terminal-size)
                         ((cols lines) (max 8 (min cols (* 2 (- lines 3))))))))))
    (unless (memq mode '(2d 3d))
      (scm-error 'wrong-type-arg "show"
                 "Wrong type argument (expecting mode 2d, 3d or auto): ~s"
                 (list mode) (list mode)))
    (let ((img (if (eq? mode '2d)
                   (render-2d shape #:size size #:bounds bounds #:backend backend
                              #:precision precision #:vars vars)
                   (render-3d shape #:size size #:bounds bounds #:backend backend
                              #:precision precision #:mode 'shaded #:vars vars))))
      (if file
          (begin (image-write-png img file) file)
          (begin (image->terminal img (current-output-port) #:color color)
                 *unspecified*)))))
