/*
 * fuzz-sexp.c - libFuzzer target of the S-expression reader
 * (tests/fuzz/build.sh builds it).
 */
#include "fuzz-common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_one(data, size, MPR_FORMAT_SEXP, 0);
    return 0;
}
