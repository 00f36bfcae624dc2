# kinect2hull: the two commands a user needs are `make demo` and `make test`.
# Both create .venv, install the package (editable) with what it needs, and install
# the system libraries Open3D needs when they are missing (Debian/Ubuntu, as root).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_OUT ?= out/demo

.PHONY: demo demo-live test bench lint sysdeps clean

sysdeps:
	@missing=""; \
	for lib in libusb-1.0.so.0 libgomp.so.1 libGL.so.1 libEGL.so.1; do \
	  ldconfig -p 2>/dev/null | grep -q "$$lib" || missing="$$missing $$lib"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system libraries for Open3D (missing:$$missing)"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    libusb-1.0-0 libgomp1 libgl1 libegl1 >/dev/null; \
	fi
	@# headless Chromium for the viewer's browser test (tests/test_viewer.py)
	@if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then \
	  echo "installing chromium (the viewer's browser test)"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; \
	fi

$(STAMP): pyproject.toml | sysdeps
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[dev,dask]"
	touch $(STAMP)

demo: sysdeps $(STAMP)
	$(VENV)/bin/kinect2hull run pipelines/demo.toml -o $(DEMO_OUT)

# the closed loop in simulation: live hulls of the moving scene, the JACO in view,
# the sliding controller on them (out/live: trajectory.csv, metrics.json, replay.png)
demo-live: sysdeps $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/kinect2hull live --synthetic box-bottle-moving \
	  --robot jaco --replay sliding -o out/live

test: sysdeps $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest

bench: sysdeps $(STAMP)
	@for b in bench/*.py; do echo "== $$b"; OMP_NUM_THREADS=1 $(PY) $$b --json || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check kinect2hull tests bench
	$(VENV)/bin/ruff format --check kinect2hull tests bench

clean:
	rm -rf $(VENV) out .pytest_cache
