;;; blobby.scm -- an organic shape: a seed pod.
;;;
;;; A body and five tentacles joined with smooth (polynomial) unions, the
;;; whole twisted about its axis, with dimples blended out of its surface
;;; and a gyroid-textured core showing through an opening.

(define body (ellipsoid #[0.42 0.42 0.55] #[0 0 0.05]))

;; A tentacle curls outwards: a chain of shrinking balls, blended.
(define (tentacle angle)
  (rotate-z
   (fold (lambda (i acc)
           (let* ((s (/ i 6.0))
                  (r (- 0.16 (* 0.1 s))))
             (smooth-union acc (sphere r (vec3 (+ 0.25 (* 0.55 s)) 0 (- -0.25 (* 0.45 s s)))) 0.12)))
         (sphere 0.16 #[0.25 0 -0.25])
         (iota 6 1))
   angle))

(define tentacles
  (apply union (map (lambda (i) (tentacle (* i 2/5 pi))) (iota 5))))

(define pod
  (twirl-z (smooth-union body tentacles 0.18) 1.2 0.9))

;; Dimples on the upper half.
(define dimples
  (apply union
         (map (lambda (i)
                (let ((a (* i 2/7 pi)))
                  (sphere 0.09 (vec3 (* 0.36 (cos a)) (* 0.36 (sin a)) 0.32))))
              (iota 7))))

(define opening (sphere 0.25 #[0 0 0.6]))

(define core
  (intersection (sphere 0.36 #[0 0 0.05]) (gyroid-sheet #[0.3 0.3 0.3] 0.6)))

(rotate-x (move (scale (union (smooth-difference pod (union dimples opening) 0.05) core) 0.9)
                #[0 0 0.12])
          -0.9)
