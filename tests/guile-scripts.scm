;;; guile-scripts.scm -- the programs: mpr-scm-to-vm (exit status, .vm on
;;; stdout, FILE:LINE:COL: message on stderr) and mpr-repl; and the script
;;; evaluator behind them, load-scheme-shape.

(use-modules (srfi srfi-64) (srfi srfi-1) (ice-9 rdelim) (ice-9 regex)
             (ice-9 textual-ports) (ice-9 binary-ports)
             (mpr stdlib) (mpr script))

(test-begin "guile-scripts")

(define tmp (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-scripts-" (number->string (getpid))))
(mkdir tmp)

(define (write-file name text)
  (let ((file (string-append tmp "/" name)))
    (call-with-output-file file (lambda (port) (display text port)))
    file))

(define (slurp file) (if (file-exists? file) (call-with-input-file file get-string-all) ""))

(define (shell-quote s)
  (string-append "'" (regexp-substitute/global #f "'" s 'pre "'\\''" 'post) "'"))

;; Run PROGRAM with ARGS (and STDIN text); return (status stdout stderr).
(define* (run program args #:optional (stdin ""))
  (let ((in (write-file "stdin" stdin))
        (out (string-append tmp "/stdout")) (err (string-append tmp "/stderr")))
    (let ((status (system (string-join
                           (append (map shell-quote (cons program args))
                                   (list "<" (shell-quote in) ">" (shell-quote out)
                                         "2>" (shell-quote err)))
                           " "))))
      (list (status:exit-val status) (slurp out) (slurp err)))))

(define to-vm (getenv "MPR_SCM_TO_VM"))
(define repl (and to-vm (string-append (dirname to-vm) "/mpr-repl")))

(define good (write-file "good.scm" "\
;; a test model
(define r 0.5)
(define-shape (ball x y z) (- (sqrt (+ (square x) (square y) (square z))) r))
(union ball (box #[0.2 0.2 0.2] #[1 1 1]))
"))
(define expected (union (sphere 0.5) (box #[0.2 0.2 0.2] #[1 1 1])))

(define runtime-error (write-file "runtime.scm" "\
(define a (circle 1))

(define b (+ a \"oops\"))
b
"))

(define read-error (write-file "read.scm" "\
(define a (circle 1))
(define b (+ a 2)
"))

(define not-shape (write-file "notshape.scm" "(define a 1)\n\"a string\"\n"))

(define unbound (write-file "unbound.scm" "(circle 1)\n  (frobnicate 2)\n"))

(define syntax-err (write-file "syntax.scm" "(circle 1)\n(let ((x)) x)\n"))

;; A large machine-written model, with an error in one of its bindings.
(define big-bad
  (write-file "bigbad.scm"
              (string-append
               "(lambda-shape (x y z)\n (let* (\n"
               (string-concatenate
                (map (lambda (i) (format #f "  (v~a (+ x ~a))\n" i i)) (iota 100)))
               "  (v100 (* v99 undefined-thing))\n"
               "  (v101 (max v100 v3)))\n  v101))\n")))

(define big-good
  (write-file "biggood.scm"
              (string-append
               "(define k 3)\n(lambda-shape (x y z)\n (let* (\n"
               (string-concatenate
                (map (lambda (i) (format #f "  (v~a (+ ~a ~a))\n" i (if (= i 0) "x" (format #f "v~a" (- i 1))) i))
                     (iota 100)))
               "  (v100 (* v99 k)))\n  v100))\n")))

(define (location-of message)
  ;; (LINE COL) from "FILE:LINE:COL: message".
  (let ((m (string-match ":([0-9]+):([0-9]+): " message)))
    (and m (list (string->number (match:substring m 1))
                 (string->number (match:substring m 2))))))

;;; ------------------------------------------------------------------
(test-group "load-scheme-shape"
  (test-assert "evaluates a script" (shape-equal? expected (load-scheme-shape good)))
  (test-assert "load-shape uses it for .scm" (shape-equal? expected (load-shape good)))
  (test-assert "a large lambda-shape evaluates as a let* would"
    (shape-equal? (load-scheme-shape big-good)
                  (lambda-shape (x y z)
                    (* (fold (lambda (i acc) (+ acc i)) x (iota 99 1)) 3))))
  (define (message-of thunk)
    (with-exception-handler (lambda (e) (and (mpr-error? e) (mpr-error-message e)))
      (lambda () (thunk) #f) #:unwind? #t))
  (test-equal "runtime error position" '(3 1) (location-of (message-of (lambda () (load-scheme-shape runtime-error)))))
  (test-equal "unbound variable position" '(2 3) (location-of (message-of (lambda () (load-scheme-shape unbound)))))
  (test-equal "syntax error position" '(2 1) (location-of (message-of (lambda () (load-scheme-shape syntax-err)))))
  (test-equal "error in a binding of a large lambda-shape" '(103 3)
    (location-of (message-of (lambda () (load-scheme-shape big-bad)))))
  (test-assert "read error names the file"
    (string-prefix? read-error (message-of (lambda () (load-scheme-shape read-error)))))
  (test-assert "the message says what went wrong"
    (string-contains (message-of (lambda () (load-scheme-shape unbound))) "frobnicate"))
  (test-raises "not a shape" 'mpr-error (load-scheme-shape not-shape))
  (test-raises "missing file" 'mpr-error (load-scheme-shape (string-append tmp "/none.scm")))
  (test-raises "empty file" 'mpr-error (load-scheme-shape (write-file "empty.scm" ";; nothing\n")))
  (test-raises "not a file name" 'wrong-type-arg (load-scheme-shape 42))
  (test-assert "read-scheme-shape from a string port"
    (shape-equal? (sphere 1) (read-scheme-shape (open-input-string "(sphere 1)") "<string>"))))

;;; ------------------------------------------------------------------
(if (not (and to-vm (file-exists? to-vm)))
    (tap-skip "mpr-scm-to-vm" "MPR_SCM_TO_VM is not set (run through pre-inst-env)")
    (test-group "mpr-scm-to-vm"
      (let ((r (run to-vm (list good))))
        (test-equal "a good script exits 0" 0 (car r))
        (test-assert "prints the shape as .vm"
          (shape-equal? expected (string->shape (cadr r) 'vm)))
        (test-equal "nothing on stderr" "" (caddr r)))
      (for-each
       (lambda (file line col what)
         (let ((r (run to-vm (list file))))
           (test-equal (string-append what ": exit status 1") 1 (car r))
           (test-equal (string-append what ": nothing on stdout") "" (cadr r))
           (test-assert (string-append what ": FILE:LINE:COL: message on stderr")
             (string-prefix? (format #f "~a:~a:~a: " file line col) (caddr r)))
           (test-equal (string-append what ": one line") 1
             (length (delete "" (string-split (caddr r) #\newline))))))
       (list runtime-error unbound syntax-err big-bad not-shape)
       (list 3 2 2 103 2)
       (list 1 3 1 3 1)
       (list "runtime error" "unbound variable" "syntax error" "bad binding" "not a shape"))
      (let ((r (run to-vm (list read-error))))
        (test-equal "read error: exit status 1" 1 (car r))
        (test-assert "read error: FILE:LINE:COL"
          (string-match (string-append "^" (regexp-quote read-error) ":[0-9]+:[0-9]+: ") (caddr r))))
      (let ((r (run to-vm (list (string-append tmp "/none.scm")))))
        (test-equal "missing file: exit status 1" 1 (car r))
        (test-assert "missing file: named" (string-prefix? (string-append tmp "/none.scm") (caddr r))))
      (test-equal "no argument: usage, status 2" 2 (car (run to-vm '())))
      (test-equal "--help: status 0" 0 (car (run to-vm '("--help"))))
      (let ((models (getenv "MPR_MODELS")))
        (if (and models (file-exists? (string-append models "/hello-world.scm")))
            (let ((r (run to-vm (list (string-append models "/hello-world.scm")))))
              (test-equal "a shared model: exit 0" 0 (car r))
              (test-assert "a shared model: the same tree as its .vm"
                (shape-equal? (string->shape (cadr r) 'vm)
                              (load-shape (string-append models "/hello-world.vm")))))
            (tap-skip "mpr-scm-to-vm on a shared model" "MPR_MODELS is not set")))))

;;; ------------------------------------------------------------------
(if (not (and repl (file-exists? repl)))
    (tap-skip "mpr-repl" "mpr-repl not found beside MPR_SCM_TO_VM")
    (test-group "mpr-repl"
      (let* ((png (string-append tmp "/repl.png"))
             (r (run repl '()
                     (format #f "(display (shape? (sphere 1)))\n(show (circle 0.5) ~s)\n(show (circle 0.5) #:size 8 #:color #f)\n" png))))
        (test-equal "exits 0 at end of input" 0 (car r))
        (test-assert "the stdlib is loaded" (string-contains (cadr r) "#t"))
        (test-assert "show writes a PNG"
          (and (file-exists? png)
               (equal? #vu8(#x89 80 78 71)
                       (call-with-port (open-file png "rb") (lambda (p) (get-bytevector-n p 4))))))
        (test-assert "show draws half blocks" (string-contains (cadr r) "\u2588")))
      (let ((r (run repl (list good) "(display (shape? ball))\n")))
        (test-assert "files given are loaded first" (string-contains (cadr r) "#t")))))

(for-each (lambda (f) (when (file-exists? f) (delete-file f)))
          (map (lambda (n) (string-append tmp "/" n))
               '("good.scm" "runtime.scm" "read.scm" "notshape.scm" "unbound.scm" "syntax.scm"
                 "bigbad.scm" "biggood.scm" "empty.scm" "stdin" "stdout" "stderr" "repl.png")))
(rmdir tmp)

(test-end "guile-scripts")
