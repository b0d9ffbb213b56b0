# opencl/local.mk - rules for this area (included by Makefile.am)
