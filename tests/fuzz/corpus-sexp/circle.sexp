(max (- 0.5 (sqrt (+ (square x) (square y)))) (- z 1))
