;;; guile-models.scm -- the shared benchmark models: each NAME.scm, evaluated
;;; by the Scheme front end, is the same tree (the same hash-consed node) as
;;; NAME.vm and NAME.sexp read by the C parsers, and the same tree as
;;; NAME.frep once constants are rounded to float (a .frep archive holds
;;; floats; the text forms hold the decimals that read to them, kept in
;;; double).  Skipped when MPR_MODELS is not set.

(use-modules (srfi srfi-1) (srfi srfi-64) (rnrs bytevectors) (mpr stdlib) (mpr script))

(define (to-float x)
  (let ((bv (make-bytevector 4)))
    (bytevector-ieee-single-native-set! bv 0 x)
    (bytevector-ieee-single-native-ref bv 0)))

;; A and B are the same DAG when every constant is rounded to float.
(define (same-in-float? a b)
  (let ((seen (make-hash-table)))
    (let walk ((a a) (b b))
      (let ((key (cons (shape-id a) (shape-id b))))
        (or (hash-ref seen key)
            (let ((same (and (eq? (shape-op a) (shape-op b))
                             (if (eq? (shape-op a) 'const)
                                 (= (to-float (shape-value a)) (to-float (shape-value b)))
                                 (let ((ka (shape-children a)) (kb (shape-children b)))
                                   (and (= (length ka) (length kb))
                                        (every walk ka kb)))))))
              (hash-set! seen key same)
              same))))))

(test-begin "guile-models")

(define models (getenv "MPR_MODELS"))
(define names '("hello-world" "bear" "architecture" "gears-2d" "gears-3d" "text"))

(if (not (and models (not (string-null? models))
              (file-exists? (string-append models "/hello-world.scm"))))
    (tap-skip "shared models" "MPR_MODELS is not set")
    (for-each
     (lambda (name)
       (let* ((base (string-append models "/" name))
              (scm (load-shape (string-append base ".scm"))))
         (test-assert (string-append name ".scm is a shape") (shape? scm))
         (for-each
          (lambda (ext)
            (let ((file (string-append base ext)))
              (if (file-exists? file)
                  (test-assert (string-append name ".scm is the same tree as " name ext
                                              (if (string=? ext ".frep") " in float" ""))
                    (if (string=? ext ".frep")
                        (same-in-float? scm (load-shape file))
                        (shape-equal? scm (load-shape file))))
                  (tap-skip (string-append name ext) "file missing"))))
          '(".vm" ".sexp" ".frep"))
         (test-assert (string-append name " prints back to the same tree")
           (shape-equal? scm (string->shape (shape->string scm 'vm) 'vm)))))
     names))

(test-end "guile-models")
