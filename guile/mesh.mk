# guile/mesh.mk - the (mpr mesh) module (guile/mpr/mesh.scm) and its test;
# the rest of the Guile build is in guile/local.mk, included before this.
EXTRA_DIST += tests/guile-mesh.scm

if HAVE_GUILE
dist_mprsite_DATA += guile/mpr/mesh.scm
nodist_mprccache_DATA += guile/mpr/mesh.go
guile/mpr/mesh.go: guile/mpr/ffi.go guile/mpr/kernel.go guile/mpr/repl.go
TESTS += tests/guile-mesh.scm
endif HAVE_GUILE
