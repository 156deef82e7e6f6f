# The two commands of the README, plus setup. Each is a script under tools/.
.PHONY: setup test test-core demo figure bench results clean
setup:
	bash tools/setup.sh
test:
	bash tools/run_tests.sh
test-core:
	bash tools/run_core_tests.sh
demo:
	bash tools/demo.sh
# The README's figure (docs/img/demo_path.png) from the last `make demo`.
figure:
	bash tools/env_run.sh python tools/demo_figure.py
bench:
	bash tools/bench.sh
results:
	bash tools/env_run.sh python tools/results_table.py
clean:
	rm -rf build install log out
