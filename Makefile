# The two commands of the README, plus setup. Each is a script under tools/.
.PHONY: setup test test-core demo bench results clean
setup:
	bash tools/setup.sh
test:
	bash tools/run_tests.sh
test-core:
	bash tools/run_core_tests.sh
demo:
	bash tools/demo.sh
bench:
	bash tools/bench.sh
results:
	bash tools/env_run.sh python tools/results_table.py
clean:
	rm -rf build install log out
