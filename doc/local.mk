# doc/local.mk - the Texinfo manual (`info libmpr'), whose reference chapter
# is generated from the modules' docstrings, and the manual pages.

info_TEXINFOS = doc/libmpr.texi
doc_libmpr_TEXINFOS = doc/reference.texi

# A page for every installed program; tests/guile-docs.scm checks that each
# describes every option its program's --help lists.
dist_man1_MANS = doc/man/mpr-render.1 doc/man/mpr-mesh.1
if HAVE_GUILE
dist_man1_MANS += doc/man/mpr-repl.1
endif
EXTRA_DIST += doc/man/mpr-repl.1 doc/gen-reference.scm

# distcheck builds the HTML manual instead of the DVI one (no TeX needed).
AM_DISTCHECK_DVI_TARGET = html

# Regenerate doc/reference.texi and the reference section of doc/GUILE.md
# from the docstrings (tests/guile-docs.scm fails while they are stale).
update-reference: $(nodist_mprccache_DATA)
	$(AM_V_GEN)$(top_builddir)/pre-inst-env $(GUILE) --no-auto-compile \
	  $(srcdir)/doc/gen-reference.scm update $(srcdir)
.PHONY: update-reference
