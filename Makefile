# Thin wrappers around ./run.sh (which creates .venv and installs what is missing).
.PHONY: lab test bench clean
lab:
	./run.sh lab
test:
	./run.sh test
bench:
	./run.sh test --co -q >/dev/null && for b in benchmarks/bench_*.py; do \
	  OPENBLAS_NUM_THREADS=1 .venv/bin/python $$b || exit 1; done
clean:
	rm -rf .venv lab-out rrbot-out
