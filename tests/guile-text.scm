;;; guile-text.scm -- (mpr text): the stroke font and text layout.

(use-modules (srfi srfi-64) (srfi srfi-1) (mpr stdlib))

(define (near? a b) (< (abs (- a b)) 1e-4))

(test-begin "guile-text")

(define chars (glyph-chars))
(define wanted
  (string->list
   "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789!\"#$%&'()*+,-./:;<=>?@[\\]^_`{|}~"))

(test-assert "the font covers A-Z a-z 0-9 and ASCII punctuation"
  (every (lambda (c) (memv c chars)) wanted))

;; Every glyph leaves ink inside its cell and none far outside it.
(call-with-backend 'cpu
  (lambda (be)
    (for-each
     (lambda (c)
       (let* ((s (text (string c) #[0 0]))
              (img (render-2d s #:size 32 #:bounds '((-0.5 . 1.5) (-0.7 . 1.3)) #:backend be)))
         (test-assert (format #f "glyph ~s has ink" c) (> (image-coverage img) 0))
         (test-assert (format #f "glyph ~s stays in its cell" c)
           (> (shape-eval s '(3 0.5)) 1))))
     wanted)))

(test-assert "glyphs differ"
  (let ((shapes (map (lambda (c) (text (string c))) (string->list "ABCDEFGHIJKLMNOPQRSTUVWXYZ"))))
    (= 26 (length (delete-duplicates shapes shape-equal?)))))

(define I (text "I"))
(test-assert "a stroke is inside" (< (shape-eval I '(0.065 0.5)) 0))
(test-assert "beside the stroke is outside" (> (shape-eval I '(0.3 0.5)) 0))
(test-assert "above the cap height is outside" (> (shape-eval I '(0.065 1.2)) 0))
(test-assert "the field is a distance"
  (near? (shape-eval I '(5 0.5)) (- 5 0.065 0.065)))
(test-assert "height scales the text"
  (< (shape-eval (text "I" #[0 0] #:height 2) '(0.13 1.9)) 0))
(test-assert "pos moves the text"
  (< (shape-eval (text "I" #[3 -1]) '(3.065 -0.5)) 0))
(test-assert "a line break starts a new line below"
  (< (shape-eval (text "I\nI") '(0.065 -1)) 0))
(test-assert "centered text is symmetric"
  (let ((s (text "HOH" #[0 0] #:align 'center)))
    (near? (shape-eval s '(-0.4 0.5)) (shape-eval s '(0.4 0.5)))))
(test-assert "right-aligned text ends at pos"
  (let ((s (text "I" #[2 0] #:align 'right)))
    (and (< (shape-eval s '(1.935 0.5)) 0) (> (shape-eval s '(2.1 0.5)) 0))))
(test-assert "text-width grows with the text" (< (text-width "Hi") (text-width "Hello")))
(test-assert "text-width of lines is the longest" (= (text-width "Hello\nHi") (text-width "Hello")))
(test-assert "spaces advance" (> (text-width "a b") (text-width "ab")))
(test-assert "the empty string is empty space" (= +inf.0 (shape-value (text ""))))
(test-assert "unknown characters draw as ?"
  (shape-equal? (text "\u2603") (text "?")))
(test-raises "text of a number" 'wrong-type-arg (text 42))
(test-raises "a bad alignment" 'wrong-type-arg (text "a" #[0 0] #:align 'justified))
(test-assert "text is 2D" (equal? '(x y) (shape-variables (text "Hello"))))
;; The walks over a shape's tree (shape-variables, shape-children, the
;; printer) hold the tree while the shape itself may be collected: a fresh
;; temporary each time, the collector run often. Before 2026-12-25 a
;; loop of 3000 shape-variables calls like these crashed in 2 of 12 runs
;; (a use after free), and CI's guile-text once; this one catches it only
;; sometimes.
(test-assert "tree walks survive their shape's collection"
  (let loop ((i 0) (ok #t))
    (if (= i 2000)
        ok
        (begin
          (when (zero? (modulo i 10)) (gc))
          (loop (+ i 1)
                (and ok (equal? '(x y) (shape-variables (text "Hello")))
                     (= 2 (length (shape-children (text "Hi"))))
                     (string? (object->string (text "a")))))))))

(test-end "guile-text")
