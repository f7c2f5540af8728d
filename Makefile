# One-command set-up: every target below creates or refreshes .venv on first use.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): requirements.txt setup.py setup.cfg scripts/system_deps.sh scripts/build_tf2_msgs.sh \
		$(wildcard msgs/tf2_msgs/*.* msgs/tf2_msgs/msg/*)
	PYTHON=$(PYTHON) bash scripts/system_deps.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	bash scripts/build_tf2_msgs.sh $(BIN)/python
	touch $(STAMP)

# The main job: every task with its scripted expert (one PNG per task), then the whole ROS
# graph in lockstep (sim_bridge, language, planner, controller, evaluate) driving the shipped
# LGR2 policy: instructions in words, episodes recorded to a rosbag2 bag, the success rate
# printed, a top-view plot.
demo: $(STAMP)
	$(BIN)/lgr2 demo --out out/demo
	rm -rf out/bag_pick_place
	$(BIN)/lgr2 bringup --task pick_place --mode lockstep --evaluate 3 --policy policies/pick_place/lgr2 \
		--bag out/bag_pick_place --log-dir out/logs

test: $(STAMP)
	$(BIN)/python -m pytest -q tests; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; fi; exit $$rc

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/lgr2 bench env

clean:
	rm -rf $(VENV) build *.egg-info out
