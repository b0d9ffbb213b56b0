# libmpr/mesh/local.mk - the mesher (dual contouring on the interval
# octree): stages in mesh.c, the octree in mesh-octree.c, the CPU evaluator
# in mesh-eval-cpu.c, QEFs, merging and file writers.
libmpr_la_SOURCES += \
	libmpr/mesh/mesh.c \
	libmpr/mesh/mesh-octree.c \
	libmpr/mesh/mesh-eval-cpu.c \
	libmpr/mesh/mesh-qef.c \
	libmpr/mesh/mesh-simplify.c \
	libmpr/mesh/mesh-write.c
noinst_HEADERS += \
	libmpr/mesh/mesh.h \
	libmpr/mesh/mesh-grid.h \
	libmpr/mesh/mesh-refine.h
