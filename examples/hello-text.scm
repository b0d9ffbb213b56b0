;;; hello-text.scm -- text: raised lettering on a rounded plaque.
;;;
;;; (text STRING POS) draws in the library's stroke font; its field is a
;;; true distance, so the letters can be offset and filleted onto the
;;; plaque like any other shape.

(define lines "Hello,\nlibmpr!")
(define size 0.3)                        ; cap height

(define lettering
  (extrude-z (text lines (vec2 0 0.08) #:height size #:align 'center) 0 0.07))

(define plaque
  (rounded-box-exact #[-0.9 -0.62 -0.12] #[0.9 0.55 0] 0.06))

(define rim
  (difference (rounded-box-exact #[-0.9 -0.62 -0.12] #[0.9 0.55 0.07] 0.035)
              (rounded-box-exact #[-0.8 -0.52 -0.5] #[0.8 0.45 0.5] 0.03)))

(rotate-x (rotate-z (round-union (union plaque rim) lettering 0.02) 0.2) -0.6)
