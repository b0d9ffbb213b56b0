;;; (mpr text) -- text as 2D shapes, in a stroke font of this library's own.
;;;
;;; Every glyph is a set of strokes: polylines (straight pieces and arcs cut
;;; into short chords) drawn with a round pen.  The field of a glyph is the
;;; exact distance to its strokes' centre lines minus the pen radius, taken
;;; as one square root of the least squared distance to any chord, so it is
;;; a true distance field (offset and blend it freely).
;;;
;;; Coordinates in the glyph table are in units of the cap height: the
;;; baseline is y = 0, capitals and ascenders reach 1, the x-height is 0.6
;;; and descenders go down to -0.35.  Glyph widths follow from the strokes.

(define-module (mpr text)
  #:use-module (srfi srfi-1)
  #:use-module (ice-9 match)
  #:use-module (mpr kernel)
  #:use-module (mpr vec)
  #:use-module (mpr csg)
  #:export (text text-width glyph-chars))

;;; Stroke construction helpers (points are pairs (x . y)).

(define (pl . coords)
  ;; A polyline through the points x0 y0 x1 y1 ...
  (let loop ((c coords) (acc '()))
    (match c
      (() (reverse acc))
      ((x y . rest) (loop rest (cons (cons x y) acc))))))

(define pi 3.141592653589793)

(define* (arc cx cy rx ry a0 a1)
  ;; Points along the elliptical arc about (CX, CY) with radii RX, RY from
  ;; the angle A0 to A1 in degrees (counter-clockwise when A1 > A0).
  (let* ((n (max 2 (inexact->exact (ceiling (/ (abs (- a1 a0)) 22.5))))))
    (map (lambda (i)
           (let ((a (* (/ pi 180) (+ a0 (* (- a1 a0) (/ i n))))))
             (cons (+ cx (* rx (cos a))) (+ cy (* ry (sin a))))))
         (iota (+ n 1)))))

(define (path . parts)
  ;; Several point lists joined into one stroke.
  (apply append parts))

(define (dot x y)
  ;; A dot: a stroke of one point.
  (list (cons x y)))

(define (mirror-x strokes)
  (map (lambda (s) (map (lambda (p) (cons (- (car p)) (cdr p))) s)) strokes))

;;; The glyph table: character -> list of strokes.

(define (bowl cx) (arc cx 0.3 0.25 0.3 0 360))   ; the round part of a b d o ...

(define glyph-table
  (let ((t (make-hash-table)))
    (define (def c . strokes) (hashv-set! t c strokes))
    ;; Capitals
    (def #\A (pl 0 0 0.3 1 0.6 0) (pl 0.105 0.35 0.495 0.35))
    (def #\B (path (pl 0 0.53 0.27 0.53) (arc 0.27 0.765 0.235 0.235 -90 90) (pl 0 1 0 0))
             (path (pl 0 0.53 0.28 0.53) (arc 0.28 0.265 0.265 0.265 90 -90) (pl 0.28 0 0 0)))
    (def #\C (arc 0.3 0.5 0.3 0.5 45 315))
    (def #\D (path (pl 0 0 0 1 0.2 1) (arc 0.2 0.5 0.32 0.5 90 -90) (pl 0.2 0 0 0)))
    (def #\E (pl 0.5 1 0 1 0 0 0.5 0) (pl 0 0.5 0.42 0.5))
    (def #\F (pl 0.5 1 0 1 0 0) (pl 0 0.5 0.42 0.5))
    (def #\G (path (arc 0.3 0.5 0.3 0.5 45 360) (pl 0.6 0.45 0.35 0.45)))
    (def #\H (pl 0 0 0 1) (pl 0.5 0 0.5 1) (pl 0 0.5 0.5 0.5))
    (def #\I (pl 0 0 0 1))
    (def #\J (path (pl 0.4 1 0.4 0.25) (arc 0.2 0.25 0.2 0.25 0 -180)))
    (def #\K (pl 0 0 0 1) (pl 0.5 1 0 0.38) (pl 0.16 0.58 0.52 0))
    (def #\L (pl 0 1 0 0 0.45 0))
    (def #\M (pl 0 0 0 1 0.35 0.3 0.7 1 0.7 0))
    (def #\N (pl 0 0 0 1 0.52 0 0.52 1))
    (def #\O (arc 0.3 0.5 0.3 0.5 0 360))
    (def #\P (path (pl 0 0 0 1 0.27 1) (arc 0.27 0.76 0.24 0.24 90 -90) (pl 0.27 0.52 0 0.52)))
    (def #\Q (arc 0.3 0.5 0.3 0.5 0 360) (pl 0.36 0.22 0.62 -0.06))
    (def #\R (path (pl 0 0 0 1 0.27 1) (arc 0.27 0.76 0.24 0.24 90 -90) (pl 0.27 0.52 0 0.52))
             (pl 0.24 0.52 0.52 0))
    (def #\S (path (arc 0.25 0.75 0.24 0.25 30 270) (arc 0.25 0.25 0.26 0.25 90 -150)))
    (def #\T (pl 0 1 0.6 1) (pl 0.3 1 0.3 0))
    (def #\U (path (pl 0 1 0 0.3) (arc 0.26 0.3 0.26 0.3 180 360) (pl 0.52 0.3 0.52 1)))
    (def #\V (pl 0 1 0.3 0 0.6 1))
    (def #\W (pl 0 1 0.2 0 0.4 0.75 0.6 0 0.8 1))
    (def #\X (pl 0 0 0.55 1) (pl 0 1 0.55 0))
    (def #\Y (pl 0 1 0.3 0.5 0.6 1) (pl 0.3 0.5 0.3 0))
    (def #\Z (pl 0 1 0.55 1 0 0 0.55 0))
    ;; Small letters
    (def #\a (bowl 0.25) (pl 0.5 0.6 0.5 0))
    (def #\b (pl 0 1 0 0) (bowl 0.25))
    (def #\c (arc 0.25 0.3 0.25 0.3 45 315))
    (def #\d (bowl 0.25) (pl 0.5 1 0.5 0))
    (def #\e (path (pl 0.01 0.3 0.5 0.3) (arc 0.25 0.3 0.25 0.3 0 315)))
    (def #\f (path (pl 0.12 0 0.12 0.8) (arc 0.32 0.8 0.2 0.2 180 40)) (pl 0 0.6 0.32 0.6))
    (def #\g (bowl 0.25) (path (pl 0.5 0.6 0.5 -0.1) (arc 0.25 -0.1 0.25 0.25 0 -150)))
    (def #\h (pl 0 1 0 0) (path (arc 0.25 0.35 0.25 0.25 180 0) (pl 0.5 0.35 0.5 0)))
    (def #\i (pl 0 0 0 0.6) (dot 0 0.85))
    (def #\j (path (pl 0.2 0.6 0.2 -0.12) (arc 0.05 -0.12 0.15 0.2 0 -160)) (dot 0.2 0.85))
    (def #\k (pl 0 1 0 0) (pl 0.42 0.6 0 0.22) (pl 0.14 0.34 0.45 0))
    (def #\l (pl 0 1 0 0))
    (def #\m (pl 0 0 0 0.6)
             (path (arc 0.18 0.4 0.18 0.2 180 0) (pl 0.36 0.4 0.36 0))
             (path (arc 0.54 0.4 0.18 0.2 180 0) (pl 0.72 0.4 0.72 0)))
    (def #\n (pl 0 0 0 0.6) (path (arc 0.25 0.35 0.25 0.25 180 0) (pl 0.5 0.35 0.5 0)))
    (def #\o (bowl 0.25))
    (def #\p (pl 0 0.6 0 -0.35) (bowl 0.25))
    (def #\q (bowl 0.25) (pl 0.5 0.6 0.5 -0.35))
    (def #\r (pl 0 0 0 0.6) (arc 0.25 0.35 0.25 0.25 180 55))
    (def #\s (path (arc 0.2 0.45 0.19 0.15 30 270) (arc 0.2 0.15 0.21 0.15 90 -150)))
    (def #\t (path (pl 0.12 0.9 0.12 0.14) (arc 0.27 0.14 0.15 0.14 180 300)) (pl 0 0.6 0.32 0.6))
    (def #\u (path (pl 0 0.6 0 0.25) (arc 0.25 0.25 0.25 0.25 180 360)) (pl 0.5 0.6 0.5 0))
    (def #\v (pl 0 0.6 0.25 0 0.5 0.6))
    (def #\w (pl 0 0.6 0.18 0 0.36 0.45 0.54 0 0.72 0.6))
    (def #\x (pl 0 0 0.45 0.6) (pl 0 0.6 0.45 0))
    (def #\y (pl 0 0.6 0.25 0.04) (pl 0.5 0.6 0.1 -0.35))
    (def #\z (pl 0 0.6 0.45 0.6 0 0 0.45 0))
    ;; Digits
    (def #\0 (arc 0.25 0.5 0.25 0.5 0 360) (pl 0.08 0.2 0.42 0.8))
    (def #\1 (pl 0.04 0.78 0.25 1 0.25 0) (pl 0.04 0 0.46 0))
    (def #\2 (path (arc 0.25 0.73 0.25 0.27 160 -40) (pl 0 0 0.5 0)))
    (def #\3 (path (arc 0.25 0.76 0.23 0.24 150 -90) (arc 0.25 0.26 0.26 0.26 90 -150)))
    (def #\4 (pl 0.38 0 0.38 1 0 0.3 0.52 0.3))
    (def #\5 (path (pl 0.45 1 0.05 1 0.05 0.57) (arc 0.24 0.31 0.27 0.31 125 -150)))
    (def #\6 (arc 0.25 0.3 0.25 0.3 0 360) (arc 0.5 0.34 0.5 0.66 180 100))
    (def #\7 (pl 0 1 0.5 1 0.15 0))
    (def #\8 (arc 0.25 0.76 0.21 0.24 0 360) (arc 0.25 0.26 0.25 0.26 0 360))
    (def #\9 (arc 0.25 0.7 0.25 0.3 0 360) (arc 0 0.66 0.5 0.66 0 -80))
    ;; Punctuation and symbols
    (def #\! (pl 0 1 0 0.3) (dot 0 0))
    (def #\" (pl 0 1 0 0.75) (pl 0.2 1 0.2 0.75))
    (def #\# (pl 0.12 0.05 0.22 0.95) (pl 0.35 0.05 0.45 0.95)
             (pl 0 0.33 0.55 0.33) (pl 0.03 0.67 0.58 0.67))
    (def #\$ (path (arc 0.25 0.72 0.24 0.2 30 270) (arc 0.25 0.32 0.26 0.2 90 -150))
             (pl 0.25 -0.05 0.25 1.05))
    (def #\% (pl 0 0 0.55 1) (arc 0.1 0.84 0.1 0.14 0 360) (arc 0.45 0.16 0.1 0.14 0 360))
    (def #\& (path (pl 0.6 0 0.12 0.6) (arc 0.23 0.79 0.16 0.19 240 -40)
                   (pl 0.35 0.67 0.04 0.4) (arc 0.22 0.22 0.22 0.22 150 300) (pl 0.33 0.03 0.6 0.35)))
    (def #\' (pl 0 1 0 0.75))
    (def #\( (arc 0.5 0.45 0.5 0.75 130 230))
    (def #\) (arc 0 0.45 0.5 0.75 50 -50))
    (def #\* (pl 0.25 0.95 0.25 0.45) (pl 0.03 0.825 0.47 0.575) (pl 0.03 0.575 0.47 0.825))
    (def #\+ (pl 0.25 0.2 0.25 0.7) (pl 0 0.45 0.5 0.45))
    (def #\, (pl 0.08 0.04 0 -0.18))
    (def #\- (pl 0 0.45 0.35 0.45))
    (def #\. (dot 0 0))
    (def #\/ (pl 0 -0.05 0.45 1.05))
    (def #\: (dot 0 0) (dot 0 0.5))
    (def #\; (dot 0.08 0.5) (pl 0.08 0.04 0 -0.18))
    (def #\< (pl 0.45 0.8 0 0.45 0.45 0.1))
    (def #\= (pl 0 0.3 0.45 0.3) (pl 0 0.6 0.45 0.6))
    (def #\> (pl 0 0.8 0.45 0.45 0 0.1))
    (def #\? (path (arc 0.25 0.75 0.25 0.25 160 -50) (pl 0.25 0.42 0.25 0.28)) (dot 0.25 0))
    (def #\@ (arc 0.42 0.45 0.17 0.2 0 360)
             (path (pl 0.59 0.65 0.59 0.32) (arc 0.7 0.32 0.11 0.12 180 360)
                   (arc 0.44 0.45 0.37 0.45 0 300)))
    (def #\[ (pl 0.25 1.05 0 1.05 0 -0.15 0.25 -0.15))
    (def #\\ (pl 0 1.05 0.45 -0.05))
    (def #\] (pl 0 1.05 0.25 1.05 0.25 -0.15 0 -0.15))
    (def #\^ (pl 0 0.7 0.25 1 0.5 0.7))
    (def #\_ (pl 0 -0.15 0.55 -0.15))
    (def #\` (pl 0 1 0.15 0.8))
    (def #\{ (pl 0.3 1.05 0.15 0.97 0.15 0.55 0 0.45 0.15 0.35 0.15 -0.07 0.3 -0.15))
    (def #\| (pl 0 1.05 0 -0.2))
    (def #\} (pl 0 1.05 0.15 0.97 0.15 0.55 0.3 0.45 0.15 0.35 0.15 -0.07 0 -0.15))
    (def #\~ (pl 0 0.4 0.12 0.5 0.25 0.45 0.38 0.4 0.5 0.5))
    t))

(define space-width 0.35)
(define glyph-gap 0.12)          ; between the inks of neighbours, at pen 0
(define line-spacing 1.45)

(define (glyph-chars)
  "The characters the font has glyphs for (others are drawn as ?)."
  (sort (hash-map->list (lambda (k v) k) glyph-table) char<?))

(define (glyph-strokes c)
  (or (hashv-ref glyph-table c) (hashv-ref glyph-table #\?)))

(define (strokes-extent strokes)
  ;; (xmin . xmax) of the centre lines.
  (let ((xs (append-map (lambda (s) (map car s)) strokes)))
    (cons (apply min xs) (apply max xs))))

(define (advance c pen)
  (if (char=? c #\space)
      space-width
      (let ((e (strokes-extent (glyph-strokes c))))
        (+ (- (cdr e) (car e)) (* 2 pen) glyph-gap))))

;;; Fields

(define (squared-distances strokes x y ox oy k)
  ;; For each chord of STROKES placed with its left edge at OX, baseline at
  ;; OY and scaled by K: the squared distance from (X, Y) to the chord.
  (append-map
   (lambda (s)
     (if (null? (cdr s))
         (let ((p (car s)))
           (list (+ (square (- x (+ ox (* k (car p))))) (square (- y (+ oy (* k (cdr p))))))))
         (filter-map
          (lambda (a b)
            (let* ((ax (+ ox (* k (car a)))) (ay (+ oy (* k (cdr a))))
                   (bx (+ ox (* k (car b)))) (by (+ oy (* k (cdr b))))
                   (dx (- bx ax)) (dy (- by ay))
                   (l2 (+ (* dx dx) (* dy dy))))
              (and (> l2 0)
                   (let* ((px (- x ax)) (py (- y ay))
                          (h (min 1 (max 0 (* (+ (* px dx) (* py dy)) (/ 1 l2))))))
                     (+ (square (- px (* dx h))) (square (- py (* dy h))))))))
          (drop-right s 1) (cdr s))))
   strokes))

(define (balanced-min items)
  ;; min of a non-empty list as a balanced tree (shallow for long lists).
  (let loop ((items items))
    (if (null? (cdr items))
        (car items)
        (loop (let pair ((l items))
                (cond ((null? l) '())
                      ((null? (cdr l)) l)
                      (else (cons (min (car l) (cadr l)) (pair (cddr l))))))))))

(define (line-width line k pen)
  (if (string-null? line)
      0
      (- (fold + 0 (map (lambda (c) (* k (advance c pen))) (string->list line)))
         (* k glyph-gap))))

(define* (text-width str #:key (height 1) (pen 0.065))
  "The width of the longest line of STR as (text STR) would draw it."
  (apply max 0 (map (lambda (line) (line-width line height pen))
                    (string-split str #\newline))))

(define* (text str #:optional (pos (vec2 0 0))
               #:key (height 1) (pen 0.065) (align 'left))
  "The string STR as a 2D shape in this library's stroke font.  The first
line starts at POS, its baseline on POS's y; capitals are HEIGHT tall and
drawn with a round pen of radius PEN (in units of HEIGHT).  Newlines start
new lines below.  ALIGN (left, center or right) places each line relative
to POS.  Characters without a glyph are drawn as ?.  An empty string is
empty space."
  (unless (string? str)
    (scm-error 'wrong-type-arg "text" "Wrong type argument in position 1 (expecting string): ~s"
               (list str) (list str)))
  (let* ((p (->vec2 pos "text"))
         (k height)
         (glyphs
          (append-map
           (lambda (line row)
             (let* ((w (line-width line k pen))
                    (x0 (- (.x p) (match align
                                    ('left 0) ('center (/ w 2)) ('right w)
                                    (_ (scm-error 'wrong-type-arg "text"
                                                  "Wrong type argument (expecting left, center or right): ~s"
                                                  (list align) (list align))))))
                    (y0 (- (.y p) (* row k line-spacing))))
               (let loop ((cs (string->list line)) (x x0) (acc '()))
                 (match cs
                   (() (reverse acc))
                   ((c . rest)
                    (loop rest (+ x (* k (advance c pen)))
                          (if (char-whitespace? c)
                              acc
                              (cons (list (glyph-strokes c) (+ x (* k pen)) y0) acc))))))))
           (string-split str #\newline)
           (iota (length (string-split str #\newline))))))
    (if (null? glyphs)
        (emptiness)
        (lambda-shape (x y)
          (balanced-min
           (map (lambda (g)
                  (match g
                    ((strokes left base)
                     ;; Glyph strokes start at their own xmin; shift to LEFT.
                     (let ((e (strokes-extent strokes)))
                       (- (sqrt (balanced-min
                                 (squared-distances strokes x y (- left (* k (car e))) base k)))
                          (* k pen))))))
                glyphs))))))
