#!/usr/bin/env bash
# One-shot GPU check for ganvo_lite: measures what the README's "Training on a GPU" section needs.
#
#   bash research/gpu_check.sh            # results in $OUT if set (the device runner's folder), else ./gpu_results
#
# Stages (each under its own timeout; a failing stage is recorded and the next one still runs):
#   1. environment: nvidia-smi, torch / CUDA versions, GPU name and memory
#   2. python -m ganvo_lite bench --device cuda (all sections: warp, models, training, data)
#   3. one training step of the "kitti" preset (paper: 128x416, batch 8) in fp32 and bf16 (and fp16):
#      median step time, snippets/s, peak GPU memory
#   4. a short real training run on the miniature dataset (kitti preset, bf16, 4 workers), then evaluate:
#      end-to-end steps/s including data loading, validation and checkpoints
# Total: about 5 minutes on one H100 (budget 10). Everything it writes is under $RESULTS.
set -u
cd "$(dirname "$0")/.."
RESULTS="${OUT:-./gpu_results}"
mkdir -p "$RESULTS"
PY="${PYTHON:-python}"
export TQDM_DISABLE=1 PYTHONUNBUFFERED=1
STEPS="${GPU_CHECK_TRAIN_STEPS:-400}"
log() { echo "[$(date +%H:%M:%S)] $*" | tee -a "$RESULTS/SUMMARY.txt"; }
stage() {  # stage NAME TIMEOUT_S COMMAND...  (stdout+stderr to $RESULTS/NAME.log)
  local name="$1" limit="$2"; shift 2
  local t0=$SECONDS
  timeout "$limit" "$@" >"$RESULTS/$name.log" 2>&1
  local rc=$?
  log "stage $name: rc=$rc, $((SECONDS - t0)) s (log: $name.log)"
  return $rc
}

: >"$RESULTS/SUMMARY.txt"
log "ganvo_lite gpu_check, commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"

# --- 1. environment ---------------------------------------------------------------------------
nvidia-smi >"$RESULTS/nvidia_smi.txt" 2>&1 || log "nvidia-smi failed"
if ! "$PY" -c "import ganvo_lite" 2>/dev/null; then
  "$PY" -m pip install -e . --no-deps -q >"$RESULTS/pip.log" 2>&1 || log "pip install -e . failed"
fi
"$PY" - >"$RESULTS/env.json" 2>>"$RESULTS/SUMMARY.txt" <<'EOF'
import json, platform, torch
info = {"python": platform.python_version(), "torch": torch.__version__, "cuda": torch.version.cuda,
        "cuda_available": torch.cuda.is_available(), "cpu_count": __import__("os").cpu_count()}
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    info.update(gpu=p.name, gpu_memory_gib=round(p.total_memory / 2**30, 1), bf16=torch.cuda.is_bf16_supported())
print(json.dumps(info, indent=1))
EOF
cat "$RESULTS/env.json" >>"$RESULTS/SUMMARY.txt"
if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)"; then
  log "no CUDA device visible to torch: stopping (nothing below would measure a GPU)"
  exit 1
fi

# --- 2. bench on the GPU ----------------------------------------------------------------------
stage bench 240 "$PY" -m ganvo_lite bench --device cuda --repeats 10 --threads 4 --json "$RESULTS/bench_cuda.json"

# --- 3. kitti preset training step, batch 8, fp32 / bf16 / fp16 --------------------------------
stage step 180 "$PY" - "$RESULTS/step_cuda.json" <<'EOF'
"""Median time and peak memory of one training step (D update + E/G/pose update), kitti preset."""
import json, statistics, sys, time
import torch
from ganvo_lite import set_seed
from ganvo_lite.config import Config
from ganvo_lite.losses import BetaEstimator
from ganvo_lite.models import build_models
from ganvo_lite.training import make_optimisers, train_step

dev = torch.device("cuda")
torch.backends.cudnn.benchmark = True
rows = []
for amp in ("none", "bf16", "fp16"):
    for batch in (8, 16):
        cfg = Config.preset("kitti")
        cfg.train.amp, cfg.train.batch_size = amp, batch
        H, W = cfg.data.height, cfg.data.width
        set_seed(0)
        models = {k: m.to(dev) for k, m in build_models(cfg.model).items()}
        opts = make_optimisers(models, cfg)
        beta = BetaEstimator(cfg.loss.beta_momentum)
        K = torch.tensor([[0.58 * W, 0, 0.5 * W], [0, 1.92 * H, 0.5 * H], [0, 0, 1.0]], device=dev)
        g = torch.Generator().manual_seed(0)
        b = {"imgs": torch.rand(batch, cfg.data.snippet_length, 3, H, W, generator=g).to(dev),
             "K": K.expand(batch, 3, 3).contiguous()}
        torch.cuda.reset_peak_memory_stats(dev)
        times = []
        for i in range(40):
            torch.cuda.synchronize(dev)
            t0 = time.perf_counter()
            train_step(models, opts, b, cfg, beta, i)
            torch.cuda.synchronize(dev)
            if i >= 10:  # warm-up: cudnn autotuning, allocator
                times.append(time.perf_counter() - t0)
        ms = 1e3 * statistics.median(times)
        row = {"preset": "kitti", "amp": amp, "batch": batch, "size": [H, W], "median_step_ms": round(ms, 2),
               "snippets_per_s": round(1e3 * batch / ms, 1),
               "peak_mem_gib": round(torch.cuda.max_memory_allocated(dev) / 2**30, 3)}
        print(json.dumps(row), flush=True)
        rows.append(row)
        del models, opts, b
        torch.cuda.empty_cache()
json.dump({"gpu": torch.cuda.get_device_name(dev), "rows": rows}, open(sys.argv[1], "w"), indent=1)
EOF
cat "$RESULTS/step.log" >>"$RESULTS/SUMMARY.txt"

# --- 4. short real training run on the miniature dataset, then evaluate -------------------------
stage mini_render 240 "$PY" -c "from ganvo_lite.mini import ensure_mini; print(ensure_mini())"
MINI="$("$PY" -c "from ganvo_lite.paths import mini_root; print(mini_root())")"
rm -rf "$RESULTS/train_run"
stage train 300 "$PY" -m ganvo_lite train --preset kitti --data "$MINI" --out "$RESULTS/train_run" \
  --max-steps "$STEPS" --amp bf16 --workers 4 --pin-memory --log-every 25 --val-every 200 --ckpt-every 200 --quiet
tail -n 3 "$RESULTS/train.log" >>"$RESULTS/SUMMARY.txt"
if [ -f "$RESULTS/train_run/checkpoint.pt" ]; then
  stage evaluate 180 "$PY" -m ganvo_lite evaluate --checkpoint "$RESULTS/train_run/checkpoint.pt" --data "$MINI" \
    --out "$RESULTS/evaluate" --no-figures
  tail -n 20 "$RESULTS/evaluate.log" >>"$RESULTS/SUMMARY.txt"
  rm -f "$RESULTS/train_run/checkpoint.pt"  # large; the logs and the results are what matter
fi
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv >>"$RESULTS/SUMMARY.txt" 2>&1
log "done"
