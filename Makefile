# ErgoRL: `make all` = set-up + the whole workflow on the embedded default; `make test` = set-up + tests.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
CORES ?= 2
STAMP := $(VENV)/.ergorl-installed

.PHONY: all report test test-slurm setup system-deps lint clean

all: setup
	$(VENV)/bin/snakemake --cores $(CORES) all
	$(VENV)/bin/snakemake --report results/report.html

# The HTML report of a finished run: every figure and table with its caption (results/report.html).
report: setup
	$(VENV)/bin/snakemake --report results/report.html

# The SLURM integration test runs inside a one-node SLURM cluster that scripts/local_slurm.sh brings up
# (root, Debian) and always takes down again; elsewhere it is skipped and the reason printed (-rs).
test: setup
	@set +e; scripts/local_slurm.sh with $(PY) -m pytest -q -rs tests; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests: failing on purpose" >&2; exit 1; fi; exit $$rc

test-slurm: setup
	@scripts/local_slurm.sh with $(PY) -m pytest -q -rs -s tests/test_slurm.py

setup: $(STAMP)

# Debian packages (installed only when missing; needs root or sudo).
system-deps:
	@missing=""; for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then echo "installing Debian packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; fi

# Mesa EGL for MuJoCo's offscreen renderer (MUJOCO_GL=egl, no GPU needed).
DEBIAN_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri

$(STAMP): requirements.lock pyproject.toml | system-deps
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$$(grep -E '^torch==' requirements.lock)"
	$(PY) -m pip install -q -r requirements.lock
	$(PY) -m pip install -q --no-deps -e .
	$(PY) -c "import ergorl, mujoco, smplx, torch; print('ergorl', ergorl.__version__, '| mujoco', mujoco.__version__, '| torch', torch.__version__)"
	touch $@

lint: setup
	$(VENV)/bin/snakemake --lint text || true

clean:
	rm -rf results logs benchmarks .snakemake
