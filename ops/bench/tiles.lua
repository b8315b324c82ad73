-- Full map download: GET the URL given to wrk
-- (/v1/buildings/{id}/levels/0/map/tiles?since=0, the whole 100 m x 100 m
-- level, 64 dense tiles, ~8.4 MB) on every request.
local dir = debug.getinfo(1, "S").source:match("^@(.*/)") or "./"
dofile(dir .. "report.lua")
