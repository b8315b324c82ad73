-- Shared by the wrk scripts of ops/bench: per-thread random seeds and a
-- machine-readable summary line that run.sh parses.
--
--   RESULT requests=N duration_s=S rps=R p50_ms=A p90_ms=B p99_ms=C max_ms=D
--          non2xx=E connect_err=F read_err=G write_err=H timeout=I bytes=J
--
-- non2xx is wrk's errors.status: responses with status >= 400 (wrk counts
-- 4xx/5xx there; a 3xx would not be counted, and this API sends none).

local threads = {}
local next_id = 0

function setup(thread)
  next_id = next_id + 1
  thread:set("thread_id", next_id)
  table.insert(threads, thread)
end

-- A distinct random stream per thread (call from init).
function seed_random()
  math.randomseed(1000003 * (thread_id or 0) + 12345)
  for _ = 1, 10 do math.random() end
end

function done(summary, latency, requests)
  local s = summary.duration / 1e6
  local e = summary.errors
  io.write(string.format(
    "RESULT requests=%d duration_s=%.2f rps=%.1f p50_ms=%.2f p90_ms=%.2f p99_ms=%.2f max_ms=%.2f " ..
    "non2xx=%d connect_err=%d read_err=%d write_err=%d timeout=%d bytes=%d\n",
    summary.requests, s, summary.requests / s,
    latency:percentile(50) / 1000, latency:percentile(90) / 1000,
    latency:percentile(99) / 1000, latency.max / 1000,
    e.status, e.connect, e.read, e.write, e.timeout, summary.bytes))
end
