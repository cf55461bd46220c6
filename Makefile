# All targets build and reuse virtualenvs from nothing.
#   .venv    bpy 5.0.1 (numpy<2 as bpy requires), PyWavelets, test and dev tools
#   .venv42  bpy 4.2 LTS with numpy<2, for the Blender tests on the legacy action API
PYTHON ?= python3.11
VENV   := .venv
VENV42 := .venv42
VENVEXT := .venv-ext
VENV45 := .venv45
BPY45  ?= 4.5.15
BPY42  ?= 4.2.23
PY     := $(VENV)/bin/python
PY42   := $(VENV42)/bin/python
PY45   := $(VENV45)/bin/python
export BLENDER_USER_RESOURCES ?= $(CURDIR)/.blender_user

.PHONY: venv venv42 venv45 venv-ext test test-core lint demo bench extension clean

venv: $(VENV)/.done
$(VENV)/.done: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,dev,blender]'
	touch $@

# A virtualenv with one bpy release (numpy<2, as Blender ships) and optionally the project.
# $(1): folder, $(2): bpy version, $(3): extras to install the project with ("" = not at all)
define bpy_venv
$(1)/.done: pyproject.toml
	$(PYTHON) -m venv $(1)
	$(1)/bin/python -m pip install -q --upgrade pip
	$(1)/bin/python -m pip install -q 'numpy<2' 'bpy==$(2)'
	$(if $(3),$(1)/bin/python -m pip install -q -e '.[$(3)]')
	touch $$@
endef

venv42: $(VENV42)/.done
$(eval $(call bpy_venv,$(VENV42),$(BPY42),test))

# bpy 4.5: slotted actions with the 4.4/4.5 flavour of the API (fcurves.new without group)
venv45: $(VENV45)/.done
$(eval $(call bpy_venv,$(VENV45),$(BPY45),test))

# bpy without PyWavelets: the installed extension must bring its own
venv-ext: $(VENVEXT)/.done
$(eval $(call bpy_venv,$(VENVEXT),5.0.1,))

lint: venv
	$(VENV)/bin/ruff check .

# The whole suite: lint, every test on bpy 5.0.1, then the Blender tests on 4.2 LTS and 4.5.
test: lint venv venv42 venv45 venv-ext
	$(PY) -m pytest -q
	$(PY42) -m pytest -q tests/blender tests/cli tests/package
	$(PY45) -m pytest -q tests/blender tests/cli tests/package

test-core: venv
	$(PY) -m pytest -q tests/core

demo: venv
	$(PY) -m mocap_clean sample_bvh --out out --overwrite --report out/report.json --plot out/plots

bench: venv
	$(PY) bench/quality.py
	$(PY) bench/speed.py
	$(PY) bench/blender_speed.py
	$(PY) bench/batch_speed.py

extension: venv
	$(PY) tools/build_extension.py

clean:
	rm -rf $(VENV) $(VENV42) $(VENV45) $(VENVEXT) .blender_user build dist out .pytest_cache
