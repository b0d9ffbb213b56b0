/*
 * fuzz-frep.c - libFuzzer target of the .frep reader with each opcode
 * numbering (tests/fuzz/build.sh builds it).
 */
#include "fuzz-common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    fuzz_one(data, size, MPR_FORMAT_FREP, MPR_FREP_AUTO);
    fuzz_one(data, size, MPR_FORMAT_FREP, MPR_FREP_PACKED);
    fuzz_one(data, size, MPR_FORMAT_FREP, MPR_FREP_DEFAULT);
    fuzz_one(data, size, MPR_FORMAT_AUTO, 0);
    return 0;
}
