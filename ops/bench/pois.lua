-- POI search: GET /v1/buildings/{id}/pois?q=TERM with a random seeded
-- building and one of a few terms (all of which match POIs of the sample
-- office floor, some one POI, some several).
-- Args (after --): IDS_FILE (one building id a line)
local dir = debug.getinfo(1, "S").source:match("^@(.*/)") or "./"
dofile(dir .. "report.lua")

local ids = {}
local terms = { "room", "101", "kitchen", "exit", "printer", "desk", "stairs", "elevator" }

function init(args)
  local f = assert(io.open(args[1] or "", "r"), "pois.lua needs the ids file")
  for line in f:lines() do
    local id = tonumber(line)
    if id then table.insert(ids, id) end
  end
  f:close()
  assert(#ids > 0, "no building ids in " .. args[1])
  seed_random()
end

function request()
  local id = ids[math.random(#ids)]
  local q = terms[math.random(#terms)]
  return wrk.format("GET", string.format("/v1/buildings/%d/pois?q=%s", id, q))
end
