;;; (mpr ffi) -- the raw foreign-function layer over libmpr's C API.
;;;
;;; One binding per function of libmpr/mpr.h, named like the C function with
;;; dashes (mpr_tree_add -> mpr-tree-add), taking and returning exactly what
;;; the C function does: pointers are (system foreign) pointer objects,
;;; statuses are integers, nothing is wrapped, checked or freed here.  The
;;; user-facing layer is (mpr kernel); code outside it should not need this
;;; module.
;;;
;;; The library is opened on first use, not when this module is loaded, so
;;; that compiling the modules does not need the shared library.  It is
;;; looked for in $MPR_LIBDIR (set by the build tree's pre-inst-env), then
;;; in the libdir this package was configured with, then in the system's
;;; default places.

(define-module (mpr ffi)
  #:use-module (system foreign)
  #:use-module (system foreign-library)
  #:use-module (mpr config)
  #:export (libmpr
            libmpr-pointer libmpr-has-symbol?
            ;; status and errors
            mpr-version mpr-status-name mpr-status-str mpr-errmsg
            ;; opcodes
            mpr-op-arity mpr-op-name mpr-op-vm-name
            ;; trees
            mpr-tree-x mpr-tree-y mpr-tree-z mpr-tree-const mpr-tree-const-d
            mpr-tree-unary mpr-tree-binary
            mpr-tree-ref mpr-tree-unref mpr-tree-unref-pointer
            mpr-tree-op mpr-tree-value mpr-tree-lhs mpr-tree-rhs
            mpr-tree-size
            ;; text formats
            mpr-tree-parse mpr-tree-load mpr-tree-print mpr-tree-save mpr-file-write
            ;; tapes
            mpr-tape-compile mpr-tape-free-pointer
            mpr-tape-clause-count mpr-tape-slot-count
            mpr-tape-eval mpr-tape-eval-interval mpr-tape-eval-deriv
            mpr-tape-var-count mpr-tape-var-find mpr-tape-var-value mpr-tape-bind
            ;; images
            mpr-pixel-size mpr-image-write-png
            mpr-view-init mpr-view-sample mpr-render-params-init
            ;; backends and rendering
            mpr-backend-new mpr-backend-free mpr-backend-name
            mpr-backend-device mpr-backend-errmsg mpr-backend-available
            mpr-backend-list mpr-render-2d mpr-render-3d
            ;; libc
            libc-free
            ;; C struct layouts, as (system foreign) type lists
            %mpr-interval-type %mpr-view-type %mpr-image-type
            %mpr-render-params-type %mpr-stats-type
            ;; constants of mpr.h
            MPR_OK MPR_ERR_NOMEM MPR_ERR_INVALID MPR_ERR_PARSE MPR_ERR_IO
            MPR_ERR_NOBACKEND MPR_ERR_UNSUPPORTED
            MPR_OP_CONST MPR_OP_VAR_X MPR_OP_VAR_Y MPR_OP_VAR_Z MPR_OP__MAX
            MPR_FORMAT_AUTO MPR_FORMAT_SEXP MPR_FORMAT_VM MPR_FORMAT_FREP
            MPR_FREP_AUTO MPR_FREP_PACKED MPR_FREP_DEFAULT
            MPR_PIXEL_GRAY8 MPR_PIXEL_GRAY16 MPR_PIXEL_RGB8 MPR_PIXEL_BIT1
            MPR_PRECISION_SOUND MPR_PRECISION_FAST MPR_PRECISION_F64
            MPR_STATS_LEVELS))

;;; ------------------------------------------------------------------
;;; Constants (mpr.h fixes these numbers forever)

(define MPR_OK 0)
(define MPR_ERR_NOMEM 1)
(define MPR_ERR_INVALID 2)
(define MPR_ERR_PARSE 3)
(define MPR_ERR_IO 4)
(define MPR_ERR_NOBACKEND 5)
(define MPR_ERR_UNSUPPORTED 6)

(define MPR_OP_CONST 1)
(define MPR_OP_VAR_X 2)
(define MPR_OP_VAR_Y 3)
(define MPR_OP_VAR_Z 4)
(define MPR_OP__MAX 64)

(define MPR_FORMAT_AUTO 0)
(define MPR_FORMAT_SEXP 1)
(define MPR_FORMAT_VM 2)
(define MPR_FORMAT_FREP 3)
(define MPR_FREP_AUTO 0)
(define MPR_FREP_PACKED 1)
(define MPR_FREP_DEFAULT 2)

(define MPR_PIXEL_GRAY8 1)
(define MPR_PIXEL_GRAY16 2)
(define MPR_PIXEL_RGB8 3)
(define MPR_PIXEL_BIT1 4)

(define MPR_PRECISION_SOUND 0)
(define MPR_PRECISION_FAST 1)
(define MPR_PRECISION_F64 2)

(define MPR_STATS_LEVELS 4)

;;; ------------------------------------------------------------------
;;; Struct layouts, field for field as in mpr.h.  make-c-struct and
;;; parse-c-struct lay them out with the C compiler's alignment rules.

(define (repeat n x) (if (zero? n) '() (cons x (repeat (- n 1) x))))

;; typedef struct mpr_interval { float lower, upper; }
(define %mpr-interval-type (list float float))

;; typedef struct mpr_view { uint32_t width, height, depth;
;;   double lower[3], upper[3]; double matrix[4][4]; }
(define %mpr-view-type
  (append (list uint32 uint32 uint32) (repeat 3 double) (repeat 3 double)
          (repeat 16 double)))

;; typedef struct mpr_image { uint32_t width, height; size_t stride;
;;   mpr_pixel_format format; void *data; }
(define %mpr-image-type (list uint32 uint32 size_t int '*))

;; typedef struct mpr_render_params { unsigned threads;
;;   mpr_precision precision; int brute; mpr_stats *stats; float light[3];
;;   mpr_trace_fn trace; void *trace_user; int on_device; }
(define %mpr-render-params-type (list unsigned-int int int '* float float float '* '* int))

;; typedef struct mpr_stats { ... } (see mpr.h for the meaning of each)
(define %mpr-stats-type
  (append (list unsigned-int)                    ; levels
          (repeat MPR_STATS_LEVELS uint32)       ; tile_size
          (repeat (* 5 MPR_STATS_LEVELS) uint64) ; tiles filled empty ambiguous culled
          (repeat MPR_STATS_LEVELS double)       ; tape_sum
          (list uint64 double double uint64 uint64) ; points .. samples
          (list double)))                        ; device_ms

;;; ------------------------------------------------------------------
;;; Opening the library

(define %libmpr #f)

(define (libmpr)
  "Return the foreign library object of libmpr, opening it on first use."
  (or %libmpr
      (let* ((env (getenv "MPR_LIBDIR"))
             (dirs (append (if (and env (not (string-null? env))) (list env) '())
                           (list %mpr-libdir)))
             (lib (load-foreign-library "libmpr" #:search-path dirs)))
        (set! %libmpr lib)
        lib)))

(define (libmpr-pointer name)
  "Return the address of the C symbol NAME of libmpr as a pointer."
  (foreign-library-pointer (libmpr) name))

(define (libmpr-has-symbol? name)
  "True if the libmpr in use exports the C symbol NAME.  (mpr kernel) asks
this before calling functions that newer versions of the library add, such
as mpr_tree_var for free variables."
  (catch #t
    (lambda () (not (null-pointer? (libmpr-pointer name))))
    (lambda _ #f)))

;; (define-foreign NAME RETURN-TYPE "c_name" (ARG-TYPE ...)) defines NAME as
;; a procedure of as many arguments as there are ARG-TYPEs that calls the C
;; function; the symbol is resolved on the first call.
(define-syntax define-foreign
  (lambda (stx)
    (syntax-case stx ()
      ((_ name ret cname (type ...))
       (with-syntax (((arg ...) (generate-temporaries #'(type ...))))
         #'(define name
             (let ((proc #f))
               (lambda (arg ...)
                 (unless proc
                   (set! proc (pointer->procedure
                               ret (libmpr-pointer cname) (list type ...))))
                 (proc arg ...)))))))))

;;; ------------------------------------------------------------------
;;; Status codes and messages

(define-foreign mpr-version '* "mpr_version" ())
(define-foreign mpr-status-name '* "mpr_status_name" (int))
(define-foreign mpr-status-str '* "mpr_status_str" (int))
(define-foreign mpr-errmsg '* "mpr_errmsg" ())

;;; Opcodes

(define-foreign mpr-op-arity int "mpr_op_arity" (int))
(define-foreign mpr-op-name '* "mpr_op_name" (int))
(define-foreign mpr-op-vm-name '* "mpr_op_vm_name" (int))

;;; Trees

(define-foreign mpr-tree-x '* "mpr_tree_x" ())
(define-foreign mpr-tree-y '* "mpr_tree_y" ())
(define-foreign mpr-tree-z '* "mpr_tree_z" ())
(define-foreign mpr-tree-const '* "mpr_tree_const" (float))
(define-foreign mpr-tree-const-d '* "mpr_tree_const_d" (double))
(define-foreign mpr-tree-unary '* "mpr_tree_unary" (int '*))
(define-foreign mpr-tree-binary '* "mpr_tree_binary" (int '* '*))
(define-foreign mpr-tree-ref '* "mpr_tree_ref" ('*))
(define-foreign mpr-tree-unref void "mpr_tree_unref" ('*))
(define (mpr-tree-unref-pointer)
  "The address of mpr_tree_unref, for use as a pointer finalizer."
  (libmpr-pointer "mpr_tree_unref"))
(define-foreign mpr-tree-op int "mpr_tree_op" ('*))
(define-foreign mpr-tree-value float "mpr_tree_value" ('*))
(define-foreign mpr-tree-lhs '* "mpr_tree_lhs" ('*))
(define-foreign mpr-tree-rhs '* "mpr_tree_rhs" ('*))
(define-foreign mpr-tree-size size_t "mpr_tree_size" ('*))

;;; Text formats

(define-foreign mpr-tree-parse int "mpr_tree_parse" ('* size_t int unsigned-int '*))
(define-foreign mpr-tree-load int "mpr_tree_load" ('* int unsigned-int '*))
(define-foreign mpr-tree-print int "mpr_tree_print" ('* int '* '*))
(define-foreign mpr-tree-save int "mpr_tree_save" ('* '* int))
(define-foreign mpr-file-write int "mpr_file_write" ('* '* size_t))

;;; Tapes

(define-foreign mpr-tape-compile int "mpr_tape_compile" ('* '*))
(define (mpr-tape-free-pointer)
  "The address of mpr_tape_free, for use as a pointer finalizer."
  (libmpr-pointer "mpr_tape_free"))
(define-foreign mpr-tape-clause-count size_t "mpr_tape_clause_count" ('*))
(define-foreign mpr-tape-slot-count size_t "mpr_tape_slot_count" ('*))
(define-foreign mpr-tape-eval float "mpr_tape_eval" ('* float float float))
(define-foreign mpr-tape-eval-interval %mpr-interval-type "mpr_tape_eval_interval"
  ('* %mpr-interval-type %mpr-interval-type %mpr-interval-type))
(define-foreign mpr-tape-eval-deriv int "mpr_tape_eval_deriv" ('* float float float '*))
(define-foreign mpr-tape-var-count size_t "mpr_tape_var_count" ('*))
(define-foreign mpr-tape-var-find int "mpr_tape_var_find" ('* '* '*))
(define-foreign mpr-tape-var-value double "mpr_tape_var_value" ('* size_t))
(define-foreign mpr-tape-bind int "mpr_tape_bind" ('* '* size_t '*))

;;; Images

(define-foreign mpr-pixel-size size_t "mpr_pixel_size" (int))
(define-foreign mpr-image-write-png int "mpr_image_write_png" ('* '*))

;;; Views and parameters

(define-foreign mpr-view-init void "mpr_view_init" ('* uint32 uint32 uint32))
(define-foreign mpr-view-sample int "mpr_view_sample" ('* int uint32 uint32 uint32 '*))
(define-foreign mpr-render-params-init void "mpr_render_params_init" ('*))

;;; Backends and rendering

(define-foreign mpr-backend-new int "mpr_backend_new" ('* int '*))
(define-foreign mpr-backend-free void "mpr_backend_free" ('*))
(define-foreign mpr-backend-name '* "mpr_backend_name" ('*))
(define-foreign mpr-backend-device '* "mpr_backend_device" ('*))
(define-foreign mpr-backend-errmsg '* "mpr_backend_errmsg" ('*))
(define-foreign mpr-backend-available int "mpr_backend_available" ('*))
(define-foreign mpr-backend-list '* "mpr_backend_list" ())
(define-foreign mpr-render-2d int "mpr_render_2d" ('* '* '* '* '*))
(define-foreign mpr-render-3d int "mpr_render_3d" ('* '* '* '* '* '* '*))

;;; libc's free(), for the strings mpr_tree_print returns.

(define libc-free
  (let ((proc #f))
    (lambda (ptr)
      (unless proc
        (set! proc (pointer->procedure
                    void (foreign-library-pointer (load-foreign-library #f) "free")
                    (list '*))))
      (proc ptr))))
