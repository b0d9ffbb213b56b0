; every operator
(min (+ x y z) (* x 2 -3.5e-2) (- x) (- x y) (/ x .5)
 (max (abs x) (neg y) (sin z) (cos x) (tan y) (asin z))
 (acos x) (atan y) (atan y x) (atan2 x y) (exp z) (log x) (pow x 2) (mod y 1.5) (sqrt X) (square Y) Z)
