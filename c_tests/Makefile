# Pure-C tests of the generated kernels: no Python needed.
#
#   make -C c_tests              host tests: {gcc, clang} x {f64 (C89), f32 (C99)},
#                                strict warnings, then the same under ASan + UBSan
#   make -C c_tests valgrind     the gcc builds under valgrind memcheck
#   make -C c_tests arm          Cortex-M4F build + run under qemu (mps2-an386)
#   make -C c_tests nm-check     no double-precision libm symbol / __aeabi_d* helper in f32
#   make -C c_tests sizes        per-kernel code size and stack table -> build/arm/SIZES.md
#   make -C c_tests update-sizes the same, copied to the committed arm/SIZES.md
#   make -C c_tests run-gcc-f32  one configuration (run-<cc>-<variant>[-san])
#   make -C c_tests fixed        fixed point: the property harness fuzz/fuzz_fixed.c,
#                                FIXED_N (100,000) inputs, UBSan + range checks;
#                                fixed-arm: 5,000 on the Cortex-M4F
#   make -C c_tests fixed-golden fixed point against the golden vectors (golden_fixed.c);
#                                fixed-golden-arm on the Cortex-M4F
#
# Inputs: GEN (the folder with f64/, f32/ and fixed/, default ../generated: any
# model's, as `kr6gen generate --model M --out DIR` writes it), GOLDEN (the
# folder with <PREFIX>_golden.h, default $(GEN)/golden) and PREFIX (the model's C
# prefix; default: the one the golden header in GOLDEN is named after,
# <PREFIX>_golden.h, else kr6). Everything is written under BUILD (default
# build/, gitignored).

GEN ?= ../generated
GOLDEN ?= $(GEN)/golden
GOLDEN_FOUND := $(notdir $(firstword $(sort $(wildcard $(GOLDEN)/*_golden.h))))
PREFIX ?= $(if $(GOLDEN_FOUND),$(GOLDEN_FOUND:_golden.h=),kr6)
BUILD ?= build
COMPILERS ?= gcc clang
VARIANTS := f64 f32
OPT ?= -O2

WARN := -Wall -Wextra -Wpedantic -Wconversion -Werror
CFLAGS_f64 := -std=c89 $(WARN)
CFLAGS_f32 := -std=c99 $(WARN) -Wdouble-promotion -Wfloat-conversion
DEFS_f64 :=
DEFS_f32 := -DKR6G_F32
NAMES := -DKR6G_KERNELS_INCLUDE='"$(PREFIX).h"' -DKR6G_GOLDEN_INCLUDE='"$(PREFIX)_golden.h"'
# the error bounds model every operation rounded on its own: no contraction to FMA
FP := -ffp-contract=off
SAN := -fsanitize=address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
       -fno-omit-frame-pointer -g
export ASAN_OPTIONS ?= detect_leaks=0:abort_on_error=0:halt_on_error=1
export UBSAN_OPTIONS ?= halt_on_error=1:print_stacktrace=1

KSRC = $(GEN)/$(1)/$(PREFIX).c
KHDR = $(GEN)/$(1)/$(PREFIX).h
GHDR := $(GOLDEN)/$(PREFIX)_golden.h

HOST_CONFIGS := $(foreach c,$(COMPILERS),$(foreach v,$(VARIANTS),$(c)-$(v)))
SAN_CONFIGS := $(addsuffix -san,$(HOST_CONFIGS))

.PHONY: all test host san valgrind arm sizes update-sizes nm-check clean fixed fixed-arm \
        fixed-golden fixed-golden-arm \
        $(addprefix run-,$(HOST_CONFIGS) $(SAN_CONFIGS)) run-arm-f32 run-arm-f64

all test: host san

host: $(addprefix run-,$(HOST_CONFIGS))
san: $(addprefix run-,$(SAN_CONFIGS))

$(GHDR):
	@echo "$@ is missing: run 'kr6gen generate' (it writes generated/golden/), or" \
	  "'kr6gen generate --out DIR' and pass GEN=DIR" >&2; exit 1

# $(1) compiler, $(2) variant, $(3) "" or -san, $(4) extra flags
define HOST
$(BUILD)/$(1)-$(2)$(3)/kernels.o: $(call KSRC,$(2)) $(call KHDR,$(2)) Makefile
	@mkdir -p $$(@D)
	$(1) $(OPT) $(FP) $(CFLAGS_$(2)) $(4) -I$(GEN)/$(2) -c $$< -o $$@
$(BUILD)/$(1)-$(2)$(3)/runner.o: runner.c $(GHDR) $(call KHDR,$(2)) Makefile
	@mkdir -p $$(@D)
	$(1) $(OPT) $(FP) $(CFLAGS_$(2)) $(DEFS_$(2)) $(NAMES) $(4) -I$(GEN)/$(2) -I$(GOLDEN) \
	  -c $$< -o $$@
$(BUILD)/$(1)-$(2)$(3)/runner: $(BUILD)/$(1)-$(2)$(3)/runner.o $(BUILD)/$(1)-$(2)$(3)/kernels.o
	$(1) $(4) $$^ -lm -o $$@
run-$(1)-$(2)$(3): $(BUILD)/$(1)-$(2)$(3)/runner
	$(BUILD)/$(1)-$(2)$(3)/runner
endef

$(foreach c,$(COMPILERS),$(foreach v,$(VARIANTS),\
  $(eval $(call HOST,$(c),$(v),,))$(eval $(call HOST,$(c),$(v),-san,$(SAN)))))

# valgrind memcheck on the strict gcc builds: reads of uninitialised memory,
# which ASan does not see
VALGRIND ?= valgrind
run-valgrind-%: $(BUILD)/gcc-%/runner
	$(VALGRIND) -q --error-exitcode=99 --track-origins=yes $<
valgrind: run-valgrind-f64 run-valgrind-f32

# ---------------------------------------------------------------------------
# Cortex-M4F (qemu mps2-an386): the f32 kernels with the hardware FPU, and
# the f64 kernels (software double) for comparison.

ARM_CC ?= arm-none-eabi-gcc
ARM_NM ?= arm-none-eabi-nm
QEMU ?= qemu-system-arm
QEMU_TIMEOUT ?= 120
ARM_CPU := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_OPT ?= -O2
ARM_LD := -T arm/mps2_an386.ld -nostartfiles --specs=rdimon.specs -Wl,--gc-sections
ARM_KFLAGS := -ffunction-sections -fstack-usage -fcallgraph-info=su
A := $(BUILD)/arm

# $(1) variant
define ARM
$(A)/$(1)/kernels.o: $(call KSRC,$(1)) $(call KHDR,$(1)) Makefile
	@mkdir -p $$(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FP) $(CFLAGS_$(1)) $(ARM_KFLAGS) -I$(GEN)/$(1) \
	  -c $$< -o $$@
$(A)/$(1)/kernels-Os.o: $(call KSRC,$(1)) $(call KHDR,$(1)) Makefile
	@mkdir -p $$(@D)
	$(ARM_CC) $(ARM_CPU) -Os $(FP) $(CFLAGS_$(1)) $(ARM_KFLAGS) -I$(GEN)/$(1) -c $$< -o $$@
$(A)/$(1)/runner.o: runner.c $(GHDR) $(call KHDR,$(1)) Makefile
	@mkdir -p $$(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FP) $(CFLAGS_$(1)) $(DEFS_$(1)) $(NAMES) \
	  -I$(GEN)/$(1) -I$(GOLDEN) -c $$< -o $$@
$(A)/$(1)/startup.o: arm/startup.c Makefile
	@mkdir -p $$(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) -std=c99 $(WARN) -c $$< -o $$@
$(A)/$(1)/runner.elf: $(A)/$(1)/startup.o $(A)/$(1)/runner.o $(A)/$(1)/kernels.o \
                      arm/mps2_an386.ld
	$(ARM_CC) $(ARM_CPU) $(ARM_LD) -Wl,-Map=$(A)/$(1)/runner.map \
	  $(A)/$(1)/startup.o $(A)/$(1)/runner.o $(A)/$(1)/kernels.o -lm -o $$@
$(A)/$(1)/kernels_only.o: arm/kernels_only.c $(GHDR) $(call KHDR,$(1)) Makefile
	@mkdir -p $$(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FP) $(CFLAGS_$(1)) $(DEFS_$(1)) $(NAMES) \
	  -I$(GEN)/$(1) -I$(GOLDEN) -c $$< -o $$@
$(A)/$(1)/kernels_only.elf: $(A)/$(1)/startup.o $(A)/$(1)/kernels_only.o $(A)/$(1)/kernels.o \
                            arm/mps2_an386.ld
	$(ARM_CC) $(ARM_CPU) $(ARM_LD) $(A)/$(1)/startup.o $(A)/$(1)/kernels_only.o \
	  $(A)/$(1)/kernels.o -lm -o $$@
run-arm-$(1): $(A)/$(1)/runner.elf
	timeout $(QEMU_TIMEOUT) $(QEMU) -M mps2-an386 -nographic -monitor none -serial none \
	  -semihosting-config enable=on,target=native -kernel $$<
endef

$(foreach v,$(VARIANTS),$(eval $(call ARM,$(v))))

arm: run-arm-f32 run-arm-f64

# nm: no double-precision libm function in the f32 kernels (host objects of
# both compilers, the Cortex-M4F object and the kernels-only image), and no
# __aeabi_d* soft-double helper (nor a conversion to double) in the
# Cortex-M4F object and image.
DOUBLE_LIBM := sin cos sincos tan sqrt atan2 atan asin acos floor ceil fabs fmod exp log pow \
               hypot round trunc
DOUBLE_RE := $(subst $() ,|,$(DOUBLE_LIBM))
ARM_DOUBLE_RE := $(DOUBLE_RE)|__aeabi_d.*|__aeabi_(u?i|u?l|f)2d|__ieee754_(sqrt|atan2|atan|rem_pio2)|__kernel_(sin|cos|tan|rem_pio2)
HOST_F32 := $(foreach c,$(COMPILERS),$(BUILD)/$(c)-f32/kernels.o)
ARM_F32 := $(A)/f32/kernels.o $(A)/f32/kernels_only.elf
nm-check: $(HOST_F32) $(ARM_F32)
	@fail=0; \
	for f in $(HOST_F32); do \
	  bad=$$(nm $$f | awk '{print $$NF}' | grep -xE '$(DOUBLE_RE)' | tr '\n' ' '); \
	  if [ -n "$$bad" ]; then echo "FAIL $$f: double libm: $$bad"; fail=1; \
	  else echo "ok   $$f: no double libm symbol (calls: $$(nm -u $$f | awk '{print $$NF}' | tr '\n' ' '))"; fi; \
	done; \
	for f in $(ARM_F32); do \
	  bad=$$($(ARM_NM) $$f | awk '{print $$NF}' | grep -xE '$(ARM_DOUBLE_RE)' | tr '\n' ' '); \
	  if [ -n "$$bad" ]; then echo "FAIL $$f: double: $$bad"; fail=1; \
	  else echo "ok   $$f: no double libm symbol, no __aeabi_d* helper"; fi; \
	done; \
	exit $$fail

sizes: $(foreach v,$(VARIANTS),$(A)/$(v)/kernels.o $(A)/$(v)/kernels-Os.o $(A)/$(v)/kernels_only.elf)
	python3 arm/sizes.py --build $(A) --gen $(GEN) --prefix $(PREFIX) --out $(A)/SIZES.md

# refresh the committed table (c_tests/arm/SIZES.md) from the current generated/
update-sizes: sizes
	cp $(A)/SIZES.md arm/SIZES.md

clean:
	rm -rf $(BUILD)

# The fixed-point variant: its property harness (c_tests/fuzz/fuzz_fixed.c:
# every kernel on fixed-seed in-domain and raw inputs; statuses, saturation,
# the stopping rule, outputs in range and written on every path, the identities
# between kernels within the header's bounds, every int64 -> int32 narrowing
# checked) replayed without libFuzzer, on the host under UBSan and on the
# Cortex-M4F, for any arm of 1 to 7 joints.
# The kernels are $(GEN)/fixed/$(PREFIX).{c,h} (symbols $(PREFIX)x_, macros
# <PREFIX>X_). The harness is written against kr6.h and the kr6x_/KR6X_ names:
# for another PREFIX it gets a kr6.h of its own ($(FX)/names/kr6.h, made from
# the header: it includes $(PREFIX).h and #defines each kr6x_/KR6X_ name it uses
# to the model's), found first on the include path. Its sizes and boxes come from
# $(FX)/names/fx_arrays.h (fuzz/fx_arrays.awk: every per-index family of the
# header's macros, <PREFIX>X_Q0_MIN.., as one initialiser FX_Q_MIN and its count
# FX_Q_MIN_N, which is n), made for every PREFIX.
FX := $(BUILD)/fixed
FXP := $(PREFIX)x_
FXM := $(shell echo '$(PREFIX)' | tr '[:lower:]' '[:upper:]')X
FXSRC := $(GEN)/fixed/$(PREFIX).c
FXHDR := $(GEN)/fixed/$(PREFIX).h
FXARRAYS := $(FX)/names/fx_arrays.h
ifeq ($(PREFIX),kr6)
FXNAMES := $(FXARRAYS)
else
FXNAMES := $(FX)/names/kr6.h $(FXARRAYS)
endif
FXINC := -I$(FX)/names -I$(GEN)/fixed -DKR6X_FX_ARRAYS='"fx_arrays.h"'
$(FX)/names/kr6.h: $(FXHDR) Makefile
	@mkdir -p $(@D)
	{ echo '/* made by c_tests/Makefile from $<: the kr6x_ and KR6X_ names of'; \
	  echo ' * fuzz/fuzz_fixed.c mapped to $(FXP) and $(FXM)_ (PREFIX=$(PREFIX)) */'; \
	  echo '#ifndef KR6G_FUZZ_FIXED_NAMES_H'; echo '#define KR6G_FUZZ_FIXED_NAMES_H'; \
	  echo '#include "$(PREFIX).h"'; \
	  grep -owE '$(FXP)[A-Za-z0-9_]+|$(FXM)_[A-Za-z0-9_]+' $< | LC_ALL=C sort -u | \
	    sed -E 's/^$(FXP)(.*)$$/#define kr6x_\1 $(FXP)\1/; s/^$(FXM)_(.*)$$/#define KR6X_\1 $(FXM)_\1/'; \
	  echo '#endif'; } > $@.tmp
	mv $@.tmp $@
$(FXARRAYS): $(FXHDR) fuzz/fx_arrays.awk Makefile
	@mkdir -p $(@D)
	{ echo '/* made by c_tests/Makefile from $< with fuzz/fx_arrays.awk: the per-index'; \
	  echo ' * macros of $(FXM)_ as initialisers FX_<NAME>_<MIN|MAX|ERR> and their counts */'; \
	  echo '#ifndef KR6G_FX_ARRAYS_H'; echo '#define KR6G_FX_ARRAYS_H'; \
	  echo '#include "$(PREFIX).h"'; \
	  awk -v M='$(FXM)' -f fuzz/fx_arrays.awk $<; \
	  echo '#ifdef $(FXM)_TAU_FRICTION'; \
	  echo '#define FX_TAU_FRICTION 1 /* tau includes the drives friction tau_f(qd) */'; \
	  echo '#endif'; \
	  echo '#endif'; } > $@.tmp
	mv $@.tmp $@
FXCFLAGS := -std=c99 $(WARN) -D$(FXM)_CHECK_RANGE
FXSAN := -fsanitize=undefined -fno-sanitize-recover=all
# the kernels, once per target: UBSan + range checks on the host, -O2 on the Cortex-M4F
$(FX)/host/$(PREFIX).o: $(FXSRC) $(FXHDR) Makefile
	@mkdir -p $(@D)
	gcc -O1 -g $(FXCFLAGS) $(FXSAN) -I$(GEN)/fixed -c $< -o $@
$(FX)/arm/$(PREFIX).o: $(FXSRC) $(FXHDR) Makefile
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FXCFLAGS) -I$(GEN)/fixed -c $< -o $@
# inputs `make fixed` replays
FIXED_N ?= 100000
fixed: $(FX)/host/fuzz_fixed
	$< $(FIXED_N)
$(FX)/host/fuzz_fixed: fuzz/fuzz_fixed.c $(FX)/host/$(PREFIX).o $(FXHDR) $(FXNAMES) Makefile
	@mkdir -p $(@D)
	gcc -O1 -g $(FXCFLAGS) $(FXSAN) -DKR6X_FUZZ_STANDALONE $(FXINC) fuzz/fuzz_fixed.c \
	  $(FX)/host/$(PREFIX).o -o $@
$(FX)/arm/fuzz_fixed.elf: fuzz/fuzz_fixed.c $(FX)/arm/$(PREFIX).o $(FXHDR) $(FXNAMES) \
                          $(A)/f32/startup.o arm/mps2_an386.ld Makefile
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FXCFLAGS) -DKR6X_FUZZ_STANDALONE -DKR6X_FUZZ_N=5000L \
	  $(FXINC) -c fuzz/fuzz_fixed.c -o $(FX)/arm/fuzz_fixed.o
	$(ARM_CC) $(ARM_CPU) $(ARM_LD) $(A)/f32/startup.o $(FX)/arm/fuzz_fixed.o $(FX)/arm/$(PREFIX).o \
	  -o $@
fixed-arm: $(FX)/arm/fuzz_fixed.elf
	timeout $(QEMU_TIMEOUT) $(QEMU) -M mps2-an386 -nographic -monitor none -serial none \
	  -semihosting-config enable=on,target=native -kernel $<

# The fixed-point variant against the golden vectors (golden_fixed.c): every
# expression kernel's vectors, the forward dynamics' round trips and the regular
# joint velocities whose inputs the fixed formats hold exactly, the outputs within
# the fixed header's bounds of the golden reference; on the host (UBSan, range
# checks) and on the Cortex-M4F.
FXGNAMES := -DKR6G_GOLDEN_INCLUDE='"$(PREFIX)_golden.h"'
fixed-golden: $(FX)/host/golden_fixed
	$<
$(FX)/host/golden_fixed: golden_fixed.c $(FX)/host/$(PREFIX).o $(FXHDR) $(FXNAMES) $(GHDR) Makefile
	@mkdir -p $(@D)
	gcc -O1 -g $(FXCFLAGS) $(FXSAN) $(FXGNAMES) $(FXINC) -I$(GOLDEN) golden_fixed.c \
	  $(FX)/host/$(PREFIX).o -o $@
$(FX)/arm/golden_fixed.elf: golden_fixed.c $(FX)/arm/$(PREFIX).o $(FXHDR) $(FXNAMES) $(GHDR) \
                            $(A)/f32/startup.o arm/mps2_an386.ld Makefile
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CPU) $(ARM_OPT) $(FXCFLAGS) $(FXGNAMES) $(FXINC) -I$(GOLDEN) \
	  -c golden_fixed.c -o $(FX)/arm/golden_fixed.o
	$(ARM_CC) $(ARM_CPU) $(ARM_LD) $(A)/f32/startup.o $(FX)/arm/golden_fixed.o \
	  $(FX)/arm/$(PREFIX).o -o $@
fixed-golden-arm: $(FX)/arm/golden_fixed.elf
	timeout $(QEMU_TIMEOUT) $(QEMU) -M mps2-an386 -nographic -monitor none -serial none \
	  -semihosting-config enable=on,target=native -kernel $<
