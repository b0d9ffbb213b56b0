(+ x inf -inf +inf 1e39 -0 5. 1E-3)
