(+ (var a 0.5) (nth-root (and (compare x y) (or z (var b))) 3) (nanfill (floor (sqrt x)) (ceil (round (not y)))))
