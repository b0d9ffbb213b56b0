# configure.ac - libmpr
AC_PREREQ([2.69])
AC_INIT([libmpr], [0.1.0], [], [libmpr])
AC_CONFIG_SRCDIR([libmpr/mpr.h])
AC_CONFIG_AUX_DIR([build-aux])
AC_CONFIG_MACRO_DIR([m4])
AC_CONFIG_HEADERS([config.h])
AM_INIT_AUTOMAKE([foreign subdir-objects -Wall -Werror color-tests parallel-tests])
AC_REQUIRE_AUX_FILE([tap-driver.sh])
AM_SILENT_RULES([yes])
AM_PROG_AR
LT_INIT
AC_PROG_CC
AC_PROG_CXX
PKG_PROG_PKG_CONFIG
PKG_INSTALLDIR

# Shared-library version (current:revision:age).
AC_SUBST([MPR_LT_VERSION], [0:0:0])

AC_SEARCH_LIBS([sqrt], [m])

# Tests and benchmarks of internal functions link the static library.
AM_CONDITIONAL([MPR_HAVE_STATIC], [test "x$enable_static" = xyes])

AC_SEARCH_LIBS([pthread_create], [pthread], [], [AC_MSG_ERROR([POSIX threads are required])])
AC_CHECK_HEADERS([stdatomic.h], [], [AC_MSG_ERROR([a C11 compiler with <stdatomic.h> is required])])

# Warnings: the tree is kept free of them.
MPR_CFLAGS="-Wall -Wextra -ffp-contract=off -fvisibility=hidden"
AC_SUBST([MPR_CFLAGS])

# ---- libpng (required: every render ends in a PNG) ---------------------
PKG_CHECK_MODULES([PNG], [libpng >= 1.6])

# ---- CUDA ---------------------------------------------------------------
AC_ARG_WITH([cuda],
  [AS_HELP_STRING([--with-cuda@<:@=DIR@:>@], [build the CUDA backend (default: if nvcc is found)])],
  [], [with_cuda=check])
have_cuda=no
NVCC=
CUDA_LIBS=
CUDA_CPPFLAGS=
AS_IF([test "x$with_cuda" != xno], [
  cuda_path="$PATH"
  AS_IF([test "x$with_cuda" != xyes && test "x$with_cuda" != xcheck],
        [cuda_path="$with_cuda/bin"; CUDA_HOME="$with_cuda"])
  AC_PATH_PROG([NVCC], [nvcc], [], [$cuda_path:/usr/local/cuda/bin])
  AS_IF([test -n "$NVCC"], [
    cuda_root=`dirname "$NVCC"`; cuda_root=`dirname "$cuda_root"`
    CUDA_CPPFLAGS="-I$cuda_root/include"
    CUDA_LIBS="-L$cuda_root/lib64 -lcudart"
    have_cuda=yes])
  AS_IF([test "x$have_cuda" = xno && test "x$with_cuda" != xcheck],
        [AC_MSG_ERROR([--with-cuda was given but nvcc was not found])])
])
AS_IF([test "x$have_cuda" = xyes], [AC_DEFINE([MPR_HAVE_CUDA], [1], [CUDA backend])])
AC_ARG_VAR([NVCC], [CUDA compiler])
AC_ARG_VAR([NVCCFLAGS], [extra flags for nvcc])
AC_SUBST([CUDA_CPPFLAGS])
AC_SUBST([CUDA_LIBS])
AM_CONDITIONAL([HAVE_CUDA], [test "x$have_cuda" = xyes])

# ---- OpenCL -------------------------------------------------------------
AC_ARG_WITH([opencl],
  [AS_HELP_STRING([--with-opencl], [build the OpenCL backend (default: if found)])],
  [], [with_opencl=check])
have_opencl=no
AS_IF([test "x$with_opencl" != xno], [
  PKG_CHECK_MODULES([OPENCL], [OpenCL], [have_opencl=yes], [
    AC_CHECK_HEADER([CL/cl.h], [
      AC_CHECK_LIB([OpenCL], [clGetPlatformIDs],
                   [have_opencl=yes; OPENCL_LIBS=-lOpenCL])])])
  AS_IF([test "x$have_opencl" = xno && test "x$with_opencl" != xcheck],
        [AC_MSG_ERROR([--with-opencl was given but OpenCL (headers and ICD loader) was not found])])
])
AS_IF([test "x$have_opencl" = xyes], [AC_DEFINE([MPR_HAVE_OPENCL], [1], [OpenCL backend])])
AC_SUBST([OPENCL_CFLAGS])
AC_SUBST([OPENCL_LIBS])
AM_CONDITIONAL([HAVE_OPENCL], [test "x$have_opencl" = xyes])

# ---- Guile --------------------------------------------------------------
AC_ARG_WITH([guile],
  [AS_HELP_STRING([--with-guile], [build the Guile bindings (default: if Guile 3.0 is found)])],
  [], [with_guile=check])
have_guile=no
AS_IF([test "x$with_guile" != xno], [
  PKG_CHECK_MODULES([GUILE], [guile-3.0], [have_guile=yes], [have_guile=no])
  AS_IF([test "x$have_guile" = xyes], [
    AC_PATH_PROGS([GUILE], [guile3.0 guile-3.0 guile])
    AC_PATH_PROGS([GUILD], [guild3.0 guild-3.0 guild])
    AS_IF([test -z "$GUILE" || test -z "$GUILD"], [have_guile=no])])
  AS_IF([test "x$have_guile" = xno && test "x$with_guile" != xcheck],
        [AC_MSG_ERROR([--with-guile was given but Guile 3.0 (guile-3.0-dev) was not found])])
])
AS_IF([test "x$have_guile" = xyes], [
  AC_DEFINE([MPR_HAVE_GUILE], [1], [Guile bindings])
  GUILE_EFFECTIVE_VERSION=`$GUILE -c '(display (effective-version))'`
  GUILE_SYSTEM_SITE=`$PKG_CONFIG --variable=sitedir guile-3.0`
  GUILE_EXTENSION=`$PKG_CONFIG --variable=extensiondir guile-3.0`])
AS_IF([test -z "$GUILE_EFFECTIVE_VERSION"], [GUILE_EFFECTIVE_VERSION=3.0])
# The modules install under the prefix, as everything else does, in the
# folders Guile's own prefix would use; the installed programs add them to
# Guile's load path.  --with-guile-site-dir puts the sources (and, unless
# --with-guile-site-ccache-dir says otherwise, the compiled .go files)
# elsewhere, such as Guile's system folders.
AC_ARG_WITH([guile-site-dir],
  [AS_HELP_STRING([--with-guile-site-dir=DIR], [where Scheme modules go (default: DATADIR/guile/site/EFFECTIVE-VERSION, under the prefix)])],
  [GUILE_SITE="$withval"; guile_site_given=yes],
  [GUILE_SITE='${datadir}/guile/site/$(GUILE_EFFECTIVE_VERSION)'; guile_site_given=no])
AC_ARG_WITH([guile-site-ccache-dir],
  [AS_HELP_STRING([--with-guile-site-ccache-dir=DIR], [where compiled Scheme modules go (default: LIBDIR/guile/EFFECTIVE-VERSION/site-ccache, or the site dir when --with-guile-site-dir is given)])],
  [GUILE_SITE_CCACHE="$withval"],
  [AS_IF([test "x$guile_site_given" = xyes], [GUILE_SITE_CCACHE="$GUILE_SITE"],
         [GUILE_SITE_CCACHE='${libdir}/guile/$(GUILE_EFFECTIVE_VERSION)/site-ccache'])])
AC_SUBST([GUILE_EFFECTIVE_VERSION])
AC_SUBST([GUILE_SITE])
AC_SUBST([GUILE_SITE_CCACHE])
AC_SUBST([GUILE_EXTENSION])
AM_CONDITIONAL([HAVE_GUILE], [test "x$have_guile" = xyes])

# ---- MPFI (the exact interval reference of tests/test-accuracy), optional
have_mpfi=yes
AC_CHECK_HEADER([mpfi.h], [], [have_mpfi=no])
AS_IF([test "x$have_mpfi" = xyes],
      [AC_CHECK_LIB([mpfi], [mpfi_init2], [:], [have_mpfi=no], [-lmpfr -lgmp])])
AM_CONDITIONAL([HAVE_MPFI], [test "x$have_mpfi" = xyes])

# ---- fuzzers (clang -fsanitize=fuzzer), optional ------------------------
AC_ARG_ENABLE([fuzzers],
  [AS_HELP_STRING([--enable-fuzzers], [build libFuzzer targets (needs clang)])],
  [], [enable_fuzzers=no])
AM_CONDITIONAL([ENABLE_FUZZERS], [test "x$enable_fuzzers" = xyes])

# Where the shared benchmark models are (tests skip when absent).
AC_ARG_VAR([MPR_MODELS], [folder of the shared benchmark models (default: ../shared/models beside the source tree)])
AS_IF([test -z "$MPR_MODELS" && test -d "$srcdir/../shared/models"],
      [MPR_MODELS=`cd "$srcdir/../shared/models" && pwd`])
AC_SUBST([MPR_MODELS])

# For the summary: the module folder with the variables expanded.
guile_site_shown=
AS_IF([test "x$have_guile" = xyes], [
  mpr_save_prefix=$prefix; mpr_save_exec_prefix=$exec_prefix
  test "x$prefix" = xNONE && prefix=$ac_default_prefix
  test "x$exec_prefix" = xNONE && exec_prefix=$prefix
  guile_site_shown=`echo "$GUILE_SITE" | sed 's|\$(GUILE_EFFECTIVE_VERSION)|'"$GUILE_EFFECTIVE_VERSION"'|'`
  for mpr_i in 1 2 3 4; do eval guile_site_shown=\"$guile_site_shown\"; done
  prefix=$mpr_save_prefix; exec_prefix=$mpr_save_exec_prefix])

AC_CONFIG_FILES([Makefile mpr.pc])
AC_OUTPUT

AC_MSG_NOTICE([
  libmpr $VERSION configured:
    CPU backend       yes (always)
    CUDA backend      $have_cuda ${NVCC}
    OpenCL backend    $have_opencl
    Guile bindings    $have_guile${guile_site_shown:+ (modules in $guile_site_shown)}
    MPFI reference    $have_mpfi (tests/test-accuracy)
    fuzzers           $enable_fuzzers
    prefix            $prefix
])
