(+ x
  ; comment (not a list)
	y)
