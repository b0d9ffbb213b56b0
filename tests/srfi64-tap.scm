;;; srfi64-tap.scm -- report SRFI-64 test results as TAP, for the Automake
;;; TAP driver.  make check loads this file before each tests/*.scm suite:
;;;     guile --no-auto-compile -l tests/srfi64-tap.scm tests/guile-FOO.scm
;;;
;;; Every test becomes one "ok N - name" or "not ok N - name" line (failures
;;; add # diagnostics: expected and actual values, the error, the source
;;; line); groups print as # comments; the plan "1..N" comes last.  A suite
;;; also gets:
;;;   (tap-skip NAME REASON)    one test reported as skipped, with a reason
;;;   (test-raises NAME KIND EXPR)  EXPR must raise an exception of KIND
;;;   (exception-kind-of THUNK) the kind of what THUNK raises, or #f

(use-modules (srfi srfi-64) (ice-9 format))

(define %tap-count 0)

(define (tap-line ok? name directive)
  (set! %tap-count (+ %tap-count 1))
  (format #t "~aok ~a - ~a~a~%" (if ok? "" "not ") %tap-count
          (string-map (lambda (c) (if (char=? c #\newline) #\space c)) name)
          (if directive (string-append " # " directive) ""))
  (force-output))

(define (tap-diagnostic fmt . args)
  (for-each (lambda (line) (format #t "#   ~a~%" line))
            (string-split (apply format #f fmt args) #\newline)))

(define (tap-skip name reason)
  (tap-line #t name (string-append "SKIP " reason)))

(define (tap-test-runner)
  (let ((runner (test-runner-null)))
    (test-runner-on-group-begin!
     runner (lambda (r name count) (format #t "# ~a~%" name)))
    (test-runner-on-test-end!
     runner
     (lambda (r)
       (let ((name (or (test-runner-test-name r) "")))
         (case (test-result-kind r)
           ((pass) (tap-line #t name #f))
           ((xpass) (tap-line #t name "TODO expected to fail"))
           ((xfail) (tap-line #f name "TODO expected failure"))
           ((skip) (tap-line #t name "SKIP"))
           (else
            (tap-line #f name #f)
            (let ((file (test-result-ref r 'source-file))
                  (line (test-result-ref r 'source-line)))
              (when line (tap-diagnostic "at ~a:~a" (or file "?") line)))
            (let ((expected (test-result-ref r 'expected-value '%none))
                  (actual (test-result-ref r 'actual-value '%none))
                  (err (test-result-ref r 'actual-error '%none)))
              (unless (eq? expected '%none) (tap-diagnostic "expected: ~s" expected))
              (unless (eq? actual '%none) (tap-diagnostic "actual:   ~s" actual))
              (unless (eq? err '%none) (tap-diagnostic "error:    ~s" err))))))))
    (test-runner-on-final!
     runner (lambda (r) (format #t "1..~a~%" %tap-count) (force-output)))
    runner))

(test-runner-factory tap-test-runner)

(define (exception-kind-of thunk)
  "The kind (key) of the exception THUNK raises, or #f if it returns."
  (with-exception-handler
   (lambda (exn)
     (exception-kind exn))
   (lambda () (thunk) #f)
   #:unwind? #t))

(define-syntax-rule (test-raises name kind expr)
  (test-equal name kind (exception-kind-of (lambda () expr))))
