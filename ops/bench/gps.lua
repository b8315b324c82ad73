-- GPS lookup: GET /v1/buildings?lat=..&lon=..&radius_m=.. at a uniformly
-- random point of the seeded area on every request.
-- Args (after --): LAT_MIN LAT_MAX LON_MIN LON_MAX RADIUS_M
local dir = debug.getinfo(1, "S").source:match("^@(.*/)") or "./"
dofile(dir .. "report.lua")

local lat_min, lat_max, lon_min, lon_max, radius

function init(args)
  lat_min, lat_max = tonumber(args[1]), tonumber(args[2])
  lon_min, lon_max = tonumber(args[3]), tonumber(args[4])
  radius = tonumber(args[5]) or 500
  assert(lat_min and lat_max and lon_min and lon_max, "gps.lua needs LAT_MIN LAT_MAX LON_MIN LON_MAX [RADIUS_M]")
  seed_random()
end

function request()
  local lat = lat_min + (lat_max - lat_min) * math.random()
  local lon = lon_min + (lon_max - lon_min) * math.random()
  return wrk.format("GET", string.format("/v1/buildings?lat=%.6f&lon=%.6f&radius_m=%g", lat, lon, radius))
end
