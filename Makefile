# All targets build and reuse virtualenvs from nothing (pip's own cache is reused between them).
#   .venv      bpy 5.0.1 (numpy<2 as bpy requires), PyWavelets, test and dev tools
#   .venv42    bpy 4.2 LTS with numpy<2 (legacy action API)
#   .venv45    bpy 4.5 LTS (slotted actions, the 4.4/4.5 flavour)
#   .venv52    bpy 5.2 LTS on Python 3.13 (numpy 2)
#   .venv53    bpy 5.3 on Python 3.13 (numpy 2)
#   .venv-ext, .venv-ext53   bpy 5.0 / 5.3 WITHOUT PyWavelets: the installed zip must bring its own
#   .venv-farm openjd-cli (Open Job Description's openjd check/summary/run) for tests/farm
# and a Debian 13 chroot with Debian's Blender 4.3.2 binary (tools/debian_blender.sh, cached
# outside the work tree) for the real-binary and UI tests.
PYTHON ?= python3.11
# Python 3.13 for Blender 5.1+: the first one that runs (pyenv's shim fails when 3.13 is not
# the selected version, so its install folder is tried too)
PYTHON313 ?= $(shell for p in python3.13 $$HOME/.pyenv/versions/3.13*/bin/python3.13 /usr/bin/python3.13; do $$p -c '' 2>/dev/null && { echo $$p; break; }; done)
VENV   := .venv
VENV42 := .venv42
VENV45 := .venv45
VENV52 := .venv52
VENV53 := .venv53
VENVEXT := .venv-ext
VENVEXT53 := .venv-ext53
VENVFARM := .venv-farm
BPY42  ?= 4.2.23
BPY45  ?= 4.5.15
BPY52  ?= 5.2.4
BPY53  ?= 5.3.1
PY     := $(VENV)/bin/python
export BLENDER_USER_RESOURCES ?= $(CURDIR)/.blender_user

.PHONY: venv venv42 venv45 venv52 venv53 venv-ext venv-ext53 venv-farm venvs debian-blender test \
	test-core test-real lint demo bench bench-publish bench-smoke extension screenshots clean

venv: $(VENV)/.done
$(VENV)/.done: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,dev,blender,dask]'
	touch $@

# A virtualenv with one bpy release and optionally the project: the one recipe for them all.
# $(1): folder, $(2): Python, $(3): bpy version, $(4): numpy requirement,
# $(5): extras to install the project with ("" = not at all)
define bpy_venv
$(1)/.done: pyproject.toml
	@test -n "$(2)" || { echo "no working python3.13 found (set PYTHON313=...)"; exit 1; }
	$(2) -m venv $(1)
	$(1)/bin/python -m pip install -q --upgrade pip
	$(1)/bin/python -m pip install -q '$(4)' 'bpy==$(3)'
	$(if $(5),$(1)/bin/python -m pip install -q -e '.[$(5)]')
	touch $$@
endef

venv42: $(VENV42)/.done
$(eval $(call bpy_venv,$(VENV42),$(PYTHON),$(BPY42),numpy<2,test))
venv45: $(VENV45)/.done
$(eval $(call bpy_venv,$(VENV45),$(PYTHON),$(BPY45),numpy<2,test))
venv52: $(VENV52)/.done
$(eval $(call bpy_venv,$(VENV52),$(PYTHON313),$(BPY52),numpy>=2,test))
venv53: $(VENV53)/.done
$(eval $(call bpy_venv,$(VENV53),$(PYTHON313),$(BPY53),numpy>=2,test))
venv-ext: $(VENVEXT)/.done
$(eval $(call bpy_venv,$(VENVEXT),$(PYTHON),5.0.1,numpy<2,))
venv-ext53: $(VENVEXT53)/.done
$(eval $(call bpy_venv,$(VENVEXT53),$(PYTHON313),$(BPY53),numpy>=2,))
# openjd-cli in a venv of its own (tests/farm finds .venv-farm/bin/openjd; the job's tasks
# run the project's .venv Python)
venv-farm: $(VENVFARM)/.done
$(VENVFARM)/.done: pyproject.toml
	$(PYTHON) -m venv $(VENVFARM)
	$(VENVFARM)/bin/python -m pip install -q --upgrade pip
	$(VENVFARM)/bin/python -m pip install -q 'openjd-cli>=0.8'
	touch $@

venvs: venv venv42 venv45 venv52 venv53 venv-ext venv-ext53 venv-farm

# Debian 13 with its own Blender 4.3.2 (Python 3.13, numpy 2.2) in a cached chroot
debian-blender:
	bash tools/debian_blender.sh build

lint: venv
	$(VENV)/bin/ruff check .

# The whole suite: lint, every test on bpy 5.0.1 (the real-binary and UI tests included), then
# the Blender, CLI and package tests on 4.2 LTS, 4.5 LTS, 5.2 LTS and 5.3.
BLENDER_TESTS := tests/blender tests/cli tests/package
test: lint venvs debian-blender
	$(PY) -m pytest -q
	$(VENV42)/bin/python -m pytest -q $(BLENDER_TESTS)
	$(VENV45)/bin/python -m pytest -q $(BLENDER_TESTS)
	$(VENV52)/bin/python -m pytest -q $(BLENDER_TESTS)
	$(VENV53)/bin/python -m pytest -q $(BLENDER_TESTS)

# Only the tests that drive the real Blender binary (install, batch command, UI under Xvfb)
test-real: venv debian-blender
	$(PY) -m pytest -q tests/real_blender

# Refresh the README's screenshots from the UI test's run
screenshots: venv debian-blender
	MOCAP_CLEAN_SCREENSHOTS=tests/real_blender/screenshots $(PY) -m pytest -q tests/real_blender -k ui

test-core: venv
	$(PY) -m pytest -q tests/core

demo: venv
	$(PY) -m mocap_clean sample_bvh --out out --overwrite --report out/report.json --plot out/plots

# Benchmarks print their tables and write them to bench/out/; bench-publish refreshes the
# tracked bench/results/ that the README quotes. bench-smoke runs every bench/*.py benchmark in
# quick mode (MOCAP_CLEAN_BENCH_QUICK=1: tiny takes, one seed, one repeat; warnings are errors
# as in the tests; tables to bench/out/quick/): make test runs it too, as tests/bench.
bench-publish: export MOCAP_CLEAN_PUBLISH = 1
bench-publish: bench
bench: venv
	$(PY) bench/quality.py
	$(PY) bench/field.py
	$(PY) bench/long_takes.py
	$(PY) bench/speed.py
	$(PY) bench/blender_speed.py
	$(PY) bench/batch_speed.py
	$(PY) bench/memory.py
	$(PY) bench/rotations.py
	$(PY) bench/body_speed.py
	$(PY) bench/feet.py

bench-smoke: venv
	$(PY) bench/smoke.py

extension: venv
	$(PY) tools/build_extension.py

clean:
	rm -rf $(VENV) $(VENV42) $(VENV45) $(VENV52) $(VENV53) $(VENVEXT) $(VENVEXT53) $(VENVFARM) \
		.blender_user \
		build dist out .pytest_cache
