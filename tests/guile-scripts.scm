;;; guile-scripts.scm -- the programs: mpr-scm-to-vm (exit status, .vm on
;;; stdout, FILE:LINE:COL: message on stderr) and mpr-repl; and the script
;;; evaluator behind them, load-scheme-shape.

(use-modules (srfi srfi-64) (srfi srfi-1) (ice-9 rdelim) (ice-9 regex)
             (ice-9 textual-ports) (ice-9 binary-ports)
             (mpr stdlib) (mpr script) (mpr repl))

(test-begin "guile-scripts")

(define tmp (string-append (or (getenv "TMPDIR") "/tmp") "/mpr-scripts-" (number->string (getpid))))
(mkdir tmp)

(define (write-file name text)
  (let ((file (string-append tmp "/" name)))
    (call-with-output-file file (lambda (port) (display text port)))
    file))

(define (slurp file) (if (file-exists? file) (call-with-input-file file get-string-all) ""))

(define (scandir* dir)
  ;; The names in DIR other than . and ..
  (let ((d (opendir dir)))
    (let loop ((acc '()))
      (let ((e (readdir d)))
        (cond ((eof-object? e) (closedir d) (sort acc string<?))
              ((member e '("." "..")) (loop acc))
              (else (loop (cons e acc))))))))

(define (shell-quote s)
  (string-append "'" (regexp-substitute/global #f "'" s 'pre "'\\''" 'post) "'"))

;; Run PROGRAM with ARGS (and STDIN text), in the folder CWD if given;
;; return (status stdout stderr).
(define* (run program args #:optional (stdin "") #:key cwd)
  (let ((in (write-file "stdin" stdin))
        (out (string-append tmp "/stdout")) (err (string-append tmp "/stderr")))
    (let ((status (system (string-join
                           (append (if cwd (list "cd" (shell-quote cwd) "&&") '())
                                   (map shell-quote (cons program args))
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
(define* (script text #:key (file "t.scm") (trusted? #f))
  (read-scheme-script (open-input-string text) #:file file #:trusted? trusted?))

(define (script-message text . opts)
  ;; The mpr-error message of evaluating TEXT, or #f if it succeeds.
  (with-exception-handler (lambda (e) (and (mpr-error? e) (mpr-error-message e)))
    (lambda () (apply script text opts) #f) #:unwind? #t))

(test-group "libfive's reader and Studio's settings"
  (test-assert "[x y z] is a vec3 in scripts"
    (equal? (vec3 1 2 3) (car (script-values (script "[1 2 3] (sphere 1)")))))
  (test-assert "[x y] is a vec2, with expressions"
    (equal? (vec2 1 5) (cadr (script-values (script "(define a 2) [1 (+ a 3)] (sphere 1)")))))
  (test-equal "{a + b} is infix" 7 (car (script-values (script "{3 + 4} (sphere 1)"))))
  (test-assert "#[x y z] still works"
    (shape-equal? (sphere 1 #[0 1 0]) (script-shape (script "(sphere 1 #[0 1 0])"))))
  (if (free-variables-supported?)
      (test-assert "#0.2 is a free variable" (var? (car (script-values (script "#0.2 (sphere 1)")))))
      (test-equal "#0.2 is its value while libmpr has no free variables" '(0.2 -3)
        (list-head (script-values (script "#0.2 #-3 (sphere 1)")) 2)))
  (test-assert "#N in a shape"
    (if (free-variables-supported?)
        ;; a variable whose value is 0.5: the sphere of radius 0.5
        (let ((s (script-shape (script "(sphere #0.5)"))))
          (and (< (abs (+ (shape-eval s 0 0 0) 0.5)) 1e-6) (< (abs (shape-eval s 0.5 0 0)) 1e-6)))
        (shape-equal? (sphere 0.5) (script-shape (script "(sphere #0.5)")))))
  (test-assert "Studio's [x y z] in a shape"
    (shape-equal? (box #[-1 -1 -1] #[1 1 0]) (script-shape (script "(box [-1 -1 -1] [1 1 0])"))))
  (test-assert "outside scripts [...] is a list again"
    (equal? '(1 2) (read (open-input-string "[1 2]"))))
  (test-assert "outside scripts #2(...) is an array again"
    (array? (read (open-input-string "#2((1 2) (3 4))"))))
  ;; Every top-level shape is drawn.
  (let ((s (script "(circle 1) (define r 2) (sphere 0.5) 42 (values (circle 3) \"x\")")))
    (test-equal "every top-level shape" 3 (length (script-shapes s)))
    (test-assert "script-shape is their union"
      (shape-equal? (script-shape s) (min (min (circle 1) (sphere 0.5)) (circle 3)))))
  (test-assert "a number alone is a constant shape" (shape-equal? (number->shape 3) (script-shape (script "3"))))
  (test-assert "no shape: an error at the last form"
    (string-prefix? "t.scm:2:1: no shape" (script-message "(define a 1)\n\"text\"")))
  ;; Settings.
  (let ((s (script "(sphere 1)\n(set-quality! 8)\n(set-resolution! 10)\n(set-bounds! [-10 -10 -5] [10 10 5])")))
    (test-equal "set-bounds!" '((-10. . 10.) (-10. . 10.) (-5. . 5.)) (script-bounds s))
    (test-equal "set-resolution!" 10 (script-resolution s))
    (test-equal "set-quality!" 8 (script-quality s))
    (test-equal "the size follows resolution and bounds" '(200 200 100) (script-size s))
    (test-equal "a Studio script of a 3D shape is drawn in 3D" '3d (script-view s))
    (test-assert "the header carries the settings"
      (every (lambda (l) (string-contains (script-header s) l))
             '("# mpr-script shapes 1\n" "# mpr-script bounds -10.0 10.0 -10.0 10.0 -5.0 5.0\n"
               "# mpr-script resolution 10\n" "# mpr-script quality 8\n"
               "# mpr-script size 200 200 100\n" "# mpr-script view 3d\n"))))
  (test-equal "a huge size is scaled down to 4096" '(4096 2048 2048)
    (script-size (script "(set-resolution! 1000) (set-bounds! [0 0 0] [8 4 4]) (sphere 1)")))
  (test-equal "a flat Studio shape is drawn in 2D" '2d
    (script-view (script "(circle 1)" #:file "flat.io")))
  (test-equal "a plain .scm script leaves the view to the renderer" #f
    (script-view (script "(sphere 1)")))
  (test-assert "bad bounds: FILE:LINE:COL"
    (string-prefix? "t.scm:2:1: " (script-message "(sphere 1)\n(set-bounds! [1 0 0] [0 1 1])")))
  (test-assert "bad quality" (script-message "(sphere 1) (set-quality! 12)"))
  (test-assert "load-scheme-shape is in (mpr stdlib)"
    (module-variable (resolve-interface '(mpr stdlib)) 'load-scheme-shape)))

(test-group "sandbox"
  (define (says? text what . opts)
    (let ((m (apply script-message text opts)))
      (and m (string-contains m what))))
  (test-assert "(system ...) is refused" (says? "(system \"true\") (sphere 1)" "system"))
  (test-assert "files cannot be written" (says? "(save-shape (sphere 1) \"x.vm\")" "save-shape"))
  (test-assert "ports cannot be opened" (says? "(open-output-file \"x\")" "open-output-file"))
  (test-assert "no module system" (says? "(use-modules (ice-9 ftw))" "use-modules"))
  (test-assert "no @" (says? "((@ (guile) system) \"true\")" "@"))
  (test-assert "no eval" (says? "(eval '(system \"true\") (interaction-environment))" "eval"))
  (test-assert "no global set!" (says? "(set! sphere 1)" "set!"))
  (test-assert "rendering is not for scripts" (says? "(render-2d (circle 1))" "render-2d"))
  (test-assert "trusted scripts have all of Guile"
    (shape-equal? (sphere 1) (script-shape (script "(if (number? (getpid)) (sphere 1))" #:trusted? #t))))
  (test-assert "an endless loop stops at the time limit, with the loop's position"
    (let ((m (parameterize ((script-time-limit 0.5))
               (script-message "(sphere 1)\n(let lp ((i 0)) (lp i))"))))
      (and m (string-prefix? "t.scm:2:1: " m) (string-contains m "time limit"))))
  (test-assert "deep recursion stops at the stack limit"
    (let ((m (script-message "(define (f n) (+ 1 (f (- n 1))))\n(f 100000000)")))
      (and m (string-prefix? "t.scm:2:1: " m) (string-contains m "stack overflow"))))
  (test-assert "allocation stops at the allocation limit"
    (let ((m (parameterize ((script-allocation-limit 20000000))
               (script-message "(let lp ((l '())) (lp (cons 1 l)))"))))
      (and m (string-contains m "allocated more"))))
  (test-assert "a script that prints still gives its shape"
    (let* ((out (open-output-string))
           (s (parameterize ((current-output-port out))
                (script-shape (script "(begin (display \"junk\") (sphere 0.5))")))))
      (and (shape-equal? s (sphere 0.5)) (string=? "junk" (get-output-string out)))))
  (test-assert "a big lambda-shape stays in the sandbox"
    (says? (string-append "(lambda-shape (x y z) (let* ("
                          (string-concatenate (map (lambda (i) (format #f "(v~a (+ x ~a)) " i i)) (iota 70)))
                          "(w (begin (system \"true\") x))) w))")
           "system")))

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
      (let* ((studio (write-file "studio.io" "(set-bounds! [-2 -2 -2] [2 2 2])\n(set-resolution! 20)\n(sphere 1)\n(box [0 0 0] [1 1 1])\n"))
             (r (run to-vm (list studio))))
        (test-equal "a Studio script: exit 0" 0 (car r))
        (test-assert "a Studio script: its settings as # mpr-script lines"
          (and (string-contains (cadr r) "# mpr-script shapes 2\n")
               (string-contains (cadr r) "# mpr-script bounds -2.0 2.0 -2.0 2.0 -2.0 2.0\n")
               (string-contains (cadr r) "# mpr-script size 80 80 80\n")
               (string-contains (cadr r) "# mpr-script view 3d\n")))
        (test-assert "a Studio script: the union of its shapes"
          (shape-equal? (string->shape (cadr r) 'vm) (min (sphere 1) (box #[0 0 0] #[1 1 1])))))
      (let* ((printing (write-file "print.scm" "(begin (display \"junk\") (sphere 0.5))\n"))
             (r (run to-vm (list printing))))
        (test-equal "a printing script: exit 0" 0 (car r))
        (test-assert "a printing script: the model on stdout is intact"
          (shape-equal? (sphere 0.5) (string->shape (cadr r) 'vm)))
        (test-equal "a printing script: what it prints goes to stderr" "junk" (caddr r)))
      (let* ((out (string-append tmp "/model.vm"))
             (r (run to-vm (list "-o" out good))))
        (test-equal "--output: exit 0" 0 (car r))
        (test-equal "--output: nothing on stdout" "" (cadr r))
        (test-assert "--output: the model in the file"
          (shape-equal? expected (load-shape out)))
        (delete-file out))
      ;; --output on a full disk (files may not grow past 512 bytes; SIGXFSZ
      ;; ignored, so the write fails with EFBIG): exit 1 with the reason,
      ;; the previous file as it was, no temporary file behind.
      (let* ((dir (string-append tmp "/full"))
             (out (string-append dir "/model.vm"))
             (big (write-file "big.scm"
                             (string-append
                              "(union "
                              (string-join (map (lambda (k) (format #f "(move (sphere 0.1) #[~a 0 0])" (/ k 10.)))
                                                (iota 40)))
                              ")\n")))
             (_ (mkdir dir))
             (_ (write-file "full/model.vm" "_0 var-x\n"))
             (r (run "/bin/sh" (list "-c" "trap '' XFSZ; ulimit -f 1 && exec \"$0\" \"$@\""
                                     to-vm "-o" out big))))
        (test-equal "--output on a full disk: exit 1" 1 (car r))
        (test-assert "--output on a full disk: the reason, once"
          (and (string-contains (caddr r) out) (string-contains (caddr r) "File too large")))
        (test-equal "--output on a full disk: the previous file as it was" "_0 var-x\n" (slurp out))
        (test-equal "--output on a full disk: no temporary file" '("model.vm") (scandir* dir))
        (delete-file out)
        (rmdir dir))
      (let ((r (run to-vm (list (write-file "system.scm" "(system \"echo pwned\")\n(sphere 1)\n")))))
        (test-equal "(system ...): exit 1" 1 (car r))
        (test-assert "(system ...): refused, not run"
          (and (string-contains (caddr r) "system.scm:1:1: ") (not (string-contains (cadr r) "pwned")))))
      (let ((r (run to-vm (list "--trusted" (write-file "trusted.scm" "(getpid)\n(sphere 1)\n")))))
        (test-equal "--trusted: all of Guile" 0 (car r)))
      (let ((r (run to-vm (list "--time-limit" "1" (write-file "loop.scm" "(sphere 1)\n(let loop () (loop))\n")))))
        (test-equal "an endless loop: exit 1" 1 (car r))
        (test-assert "an endless loop: a clear message"
          (and (string-contains (caddr r) "loop.scm:2:1: ") (string-contains (caddr r) "time limit"))))
      (let ((r (run to-vm (list (write-file "deep.scm" "(define (f n) (+ 1 (f (- n 1))))\n(f 1000000000)\n")))))
        (test-equal "deep recursion: exit 1" 1 (car r))
        (test-assert "deep recursion: a clear message"
          (and (string-contains (caddr r) "deep.scm:2:1: ") (string-contains (caddr r) "stack overflow"))))
      (test-equal "a bad option: status 2" 2 (car (run to-vm (list "--frobnicate" good))))
      (test-equal "a bad limit: status 2" 2 (car (run to-vm (list "--time-limit" "soon" good))))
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
        (test-assert "files given are loaded first" (string-contains (cadr r) "#t")))
      (let ((r (run repl (list "good.scm") "(display (shape? ball))\n" #:cwd tmp)))
        (test-assert "a relative file is found in the current folder"
          (and (string-contains (cadr r) "#t") (string=? "" (caddr r)))))
      (let ((r (run repl (list (write-file "repl.io" "(set-bounds! [-3 -3 -3] [3 3 3])\n(define b [1 2 3])\n(sphere 1)\n"))
                    "(display (list (vec3? b) (length (script-shapes script))))\n")))
        (test-assert "a Studio script: libfive's reader, definitions and the script record"
          (string-contains (cadr r) "(#t 1)")))
      (let ((r (run repl '() "(show (circle 2.5) #:size 8 #:color #f)\n(set-bounds! (vec3 -3 -3 -3) (vec3 3 3 3))\n(show (circle 2.5) #:size 8 #:color #f)\n")))
        (define lines (filter (lambda (l) (= 8 (string-length l))) (string-split (cadr r) #\newline)))
        (test-assert "set-bounds! at the prompt sets show's bounds"
          (and (= 8 (length lines))
               (string=? (car lines) (make-string 8 #\x2588))           ; [-1, 1]: all inside
               (string-prefix? " " (list-ref lines 4)))))))              ; [-3, 3]: corners outside

;;; ------------------------------------------------------------------
(define render (search-path (parse-path (or (getenv "PATH") "")) "mpr-render"))

(define (same-png? file img)
  ;; FILE holds the PNG that image-write-png writes for IMG (same pixels:
  ;; the same encoder writes the same bytes).
  (let ((ref (string-append tmp "/ref.png")))
    (image-write-png img ref)
    (let ((same (and (file-exists? file)
                     (equal? (call-with-input-file file get-bytevector-all #:binary #t)
                             (call-with-input-file ref get-bytevector-all #:binary #t)))))
      (delete-file ref)
      same)))

(if (not (and render to-vm (file-exists? to-vm)))
    (tap-skip "mpr-render on scripts" "mpr-render or MPR_SCM_TO_VM not found (run through pre-inst-env)")
    (test-group "mpr-render on scripts"
      (define png (string-append tmp "/render.png"))
      (define studio (write-file "render.io" "(sphere 1)\n(box [0 0 0] [1.5 1.5 1.5])\n(set-resolution! 24)\n(set-bounds! [-2 -2 -2] [2 2 2])\n"))
      (define studio-shape (min (sphere 1) (box #[0 0 0] #[1.5 1.5 1.5])))
      (let ((r (run render (list "-o" png studio))))
        (test-equal "a .io file is a Scheme script" 0 (car r))
        (test-assert "Studio's settings: 3D, bounds and size from the script"
          (same-png? png (render-3d studio-shape #:size 96 #:bounds 2)))
        (test-assert "the union is announced" (string-contains (caddr r) "2 top-level shapes, drawn as their union")))
      (run render (list "-2" "-s" "40" "-b" "-1,1,-1,1" "-o" png studio))
      (test-assert "options override the script's settings"
        (same-png? png (render-2d studio-shape #:size 40 #:bounds 1 #:z 0)))
      (let ((r (run render (list "-o" png (write-file "print.scm" "(begin (display \"junk\") (sphere 0.5))\n")))))
        (test-equal "a printing script renders" 0 (car r))
        (test-assert "a printing script renders its sphere"
          (same-png? png (render-2d (sphere 0.5) #:size 512)))
        (test-assert "what it prints goes to stderr" (string-contains (caddr r) "junk")))
      (let ((r (run render (list "-f" "scm" "-o" png "-") "(circle 0.5)\n")))
        (test-assert "--format scm reads a script from stdin"
          (and (= 0 (car r)) (same-png? png (render-2d (circle 0.5) #:size 512)))))
      (delete-file png)
      (let ((r (run render (list "-o" png (write-file "system.scm" "(system \"echo pwned\")\n(sphere 1)\n")))))
        (test-equal "(system ...) in a script: exit 1" 1 (car r))
        (test-assert "(system ...) in a script: refused, no image"
          (and (not (file-exists? png)) (not (string-contains (string-append (cadr r) (caddr r)) "pwned"))
               (string-contains (caddr r) "system.scm:1:1: "))))
      (let ((r (run render (list "--trusted" "-o" png (write-file "trusted.scm" "(getpid)\n(sphere 1)\n")))))
        (test-equal "--trusted: all of Guile" 0 (car r)))
      (let ((r (run render (list "--time-limit" "1" "-o" png (write-file "loop.scm" "(sphere 1)\n(let loop () (loop))\n")))))
        (test-equal "an endless loop: exit 1" 1 (car r))
        (test-assert "an endless loop: a clear message" (string-contains (caddr r) "time limit of 1 s")))
      (test-equal "a bad --time-limit: status 2" 2 (car (run render (list "--time-limit" "-3" studio))))
      (let ((r (run render (list "-t" "1" "-r" "1" "-o" png (write-file "one.scm" "(circle 0.5)\n")))))
        (test-assert "the timing line names the threads asked for"
          (string-contains (cadr r) "(CPU, 1 thread")))
      (when (file-exists? png) (delete-file png))
      ;; The command an example's header gives renders it as it is meant to
      ;; be seen: in 3D when it is a solid.
      (let ((examples (string-append (or (getenv "top_srcdir") ".") "/examples")))
        (for-each
         (lambda (name)
           (let* ((file (string-append examples "/" name))
                  (header (call-with-input-file file get-string-all))
                  (m (string-match ";;;[ ]+mpr-render ([^\n]*) -o [^ \n]+" header)))
             (when m
               (let* ((args (append (string-tokenize (match:substring m 1)) (list "-o" png)))
                      (args (map (lambda (a) (if (string-prefix? "examples/" a)
                                                 (string-append examples "/" (substring a 9))
                                                 a))
                                 args))
                      (shape (load-shape file))
                      (r (run render args)))
                 (test-assert (string-append name ": its header's mpr-render command draws it in "
                                             (if (memq 'z (shape-variables shape)) "3D" "2D"))
                   (and (= 0 (car r))
                        (same-png? png (if (memq 'z (shape-variables shape))
                                           (render-3d shape #:size 512)
                                           (render-2d shape #:size 512)))))))))
         '("bracket.scm" "hello-text.scm" "blobby.scm" "temple.scm"))
        (when (file-exists? png) (delete-file png)))))

(test-group "the REPL's banner"
  (define example (read (open-input-string repl-example)))
  (test-assert "the banner shows the example" (string-contains (repl-banner) repl-example))
  (let* ((shape (eval (cadr example) (resolve-interface '(mpr stdlib))))
         (img (render-2d shape #:size 64)))
    (define (row-empty? y) (every (lambda (x) (zero? (image-ref img x y))) (iota 64)))
    (define (column-empty? x) (every (lambda (y) (zero? (image-ref img x y))) (iota 64)))
    (test-assert "the example's shape is drawn" (> (image-coverage img) 0.05))
    (test-assert "the example's shape is not clipped by the default bounds"
      (and (row-empty? 0) (row-empty? 63) (column-empty? 0) (column-empty? 63)))))

(for-each (lambda (f) (when (file-exists? f) (delete-file f)))
          (map (lambda (n) (string-append tmp "/" n))
               '("good.scm" "runtime.scm" "read.scm" "notshape.scm" "unbound.scm" "syntax.scm"
                 "bigbad.scm" "biggood.scm" "empty.scm" "stdin" "stdout" "stderr" "repl.png"
                 "studio.io" "print.scm" "system.scm" "trusted.scm" "loop.scm" "deep.scm"
                 "repl.io" "render.io" "one.scm" "big.scm")))
(rmdir tmp)

(test-end "guile-scripts")
