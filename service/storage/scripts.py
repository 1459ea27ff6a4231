"""The Lua scripts of ``service.storage``: each write a worker makes first checks that the record still exists
and still names the writing job, so a deleted record is never recreated and a superseded job never
overwrites its successor."""

# A run that ends (finished or failed) frees the reservation every owner of its record holds for it
# (app.quota). Appended to FINISH and FAIL; ``prefix`` is the ARGV holding the key prefix (absent: skip).
_RELEASE = """
if {prefix} then
  for _, o in ipairs(redis.call('SMEMBERS', KEYS[1] .. ':owners')) do
    redis.call('ZREM', {prefix} .. ':owner:' .. o .. ':reserved', {member})
  end
end"""

# KEYS: pending. ARGV: key prefix, number of shared field/value pairs n, the n pairs, then per record:
# kind, id, request, job id, queue, time-out. Creates each record that does not exist; {1 or 0} each.
# (A batch sends its shared fields once: packing 25 arguments a record cost more than the scripts ran.)
CREATE_MANY = """
local n = tonumber(ARGV[2])
local shared = {}
for i = 3, 2 + 2 * n do shared[#shared + 1] = ARGV[i] end
local out = {}
for i = 3 + 2 * n, #ARGV, 6 do
  local kind, id = ARGV[i], ARGV[i + 1]
  local key = ARGV[1] .. ':' .. kind .. ':' .. id
  if redis.call('EXISTS', key) == 1 then
    out[#out + 1] = 0
  else
    redis.call('HSET', key, 'kind', kind, 'id', id, 'request', ARGV[i + 2], 'job_id', ARGV[i + 3],
               'queue', ARGV[i + 4], 'timeout_s', ARGV[i + 5], unpack(shared))
    redis.call('SADD', KEYS[1], kind .. ':' .. id)
    out[#out + 1] = 1
  end
end
return out
"""

# KEYS: record. ARGV: job id, now. Returns {state, request}.
CLAIM = """
local f = redis.call('HMGET', KEYS[1], 'job_id', 'status', 'request')
if not f[1] then return {'missing'} end
if f[1] ~= ARGV[1] then return {'superseded'} end
if f[2] == 'finished' or f[2] == 'failed' then return {'done'} end
redis.call('HSET', KEYS[1], 'status', 'started', 'started_at', ARGV[2], 'heartbeat_at', ARGV[2],
           'progress', '0')
return {'ok', f[3]}
"""

# KEYS: record. ARGV: job id, now, progress ('' to leave it).
BEAT = """
if redis.call('HGET', KEYS[1], 'job_id') ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'heartbeat_at', ARGV[2])
if ARGV[3] ~= '' then redis.call('HSET', KEYS[1], 'progress', ARGV[3]) end
return 1
"""

# KEYS: record, pending, result, doc, timeseries index. ARGV: job id, pending member, now, result JSON,
# blob token ('' when the run stored no blobs), invalidation channel, key prefix (owners' reservations).
FINISH = """
if redis.call('HGET', KEYS[1], 'job_id') ~= ARGV[1] then return 0 end
redis.call('SET', KEYS[3], ARGV[4])
redis.call('HSET', KEYS[1], 'status', 'finished', 'finished_at', ARGV[3], 'progress', '1')
redis.call('HDEL', KEYS[1], 'error', 'failure_kind', 'failure_t_s', 'timeseries_dropped_at')
if ARGV[5] ~= '' then
  redis.call('HSET', KEYS[1], 'blobs', ARGV[5])
  redis.call('ZADD', KEYS[5], ARGV[3], ARGV[2])
else
  redis.call('HDEL', KEYS[1], 'blobs')
end
redis.call('SREM', KEYS[2], ARGV[2])
redis.call('DEL', KEYS[4])
redis.call('PUBLISH', ARGV[6], ARGV[2])
""" + _RELEASE.format(prefix="ARGV[7]", member="ARGV[2]") + """
return 1
"""

# KEYS: record, doc. ARGV: status, finished_at, document. Cache the document only if the record is
# still in the state it was built from (a delete, resubmission or late finish changes finished_at).
PUT_DOC = """
local f = redis.call('HMGET', KEYS[1], 'status', 'finished_at')
if f[1] ~= ARGV[1] or f[2] ~= ARGV[2] then return 0 end
redis.call('SET', KEYS[2], ARGV[3])
return 1
"""

# KEYS: record, timeseries index. ARGV: member, blob token, now. Mark dropped if still that run's blobs.
DROPPED = """
redis.call('ZREM', KEYS[2], ARGV[1])
if redis.call('HGET', KEYS[1], 'blobs') ~= ARGV[2] then return 0 end
redis.call('HSET', KEYS[1], 'timeseries_dropped_at', ARGV[3])
return 1
"""

# KEYS: record, pending, doc. ARGV: job id ('' for whichever job), pending member, now, reason, channel,
# failure kind, failure time ('' each when not known: the field is removed, so no stale value is left),
# key prefix (owners' reservations).
FAIL = """
local job_id = redis.call('HGET', KEYS[1], 'job_id')
if not job_id then return 0 end
if ARGV[1] ~= '' and job_id ~= ARGV[1] then return 0 end
redis.call('HSET', KEYS[1], 'status', 'failed', 'finished_at', ARGV[3], 'error', ARGV[4])
for i, name in ipairs({'failure_kind', 'failure_t_s'}) do
  if ARGV[5 + i] ~= '' then redis.call('HSET', KEYS[1], name, ARGV[5 + i])
  else redis.call('HDEL', KEYS[1], name) end
end
redis.call('SREM', KEYS[2], ARGV[2])
redis.call('DEL', KEYS[3])
redis.call('PUBLISH', ARGV[5], ARGV[2])
""" + _RELEASE.format(prefix="ARGV[8]", member="ARGV[2]") + """
return 1
"""

# KEYS: batch hash, batch id list. ARGV: created_at, title, then the scenario ids.
CREATE_BATCH = """
if redis.call('EXISTS', KEYS[1]) == 1 then return 0 end
redis.call('HSET', KEYS[1], 'created_at', ARGV[1], 'title', ARGV[2], 'total', #ARGV - 2)
redis.call('DEL', KEYS[2])
for i = 3, #ARGV, 1000 do
  redis.call('RPUSH', KEYS[2], unpack(ARGV, i, math.min(i + 999, #ARGV)))
end
return 1
"""

# KEYS: record. ARGV: expected current job id, new job id, now, reason. Only one caller wins.
REPLACE_JOB = """
local f = redis.call('HMGET', KEYS[1], 'job_id', 'status')
if f[1] ~= ARGV[1] then return 0 end
if f[2] == 'finished' or f[2] == 'failed' then return 0 end
redis.call('HSET', KEYS[1], 'job_id', ARGV[2], 'status', 'queued', 'enqueued_at', ARGV[3],
           'progress', '0', 'requeue_reason', ARGV[4])
redis.call('HDEL', KEYS[1], 'heartbeat_at', 'started_at')
redis.call('HINCRBY', KEYS[1], 'attempts', 1)
return 1
"""

# ---------------------------------------------------------------- owners and the per-key cap (app.quota)
# The per-object keys are built inside these scripts from the prefix and a "kind:id" member (one Redis,
# not a cluster: the service never ran on one). Owner names never contain '!', so TOMBSTONE names no one.
TOMBSTONE = "!deleting"

# KEYS: the owner's reservations (zset "kind:id" -> reserved at), the owner's planned work (hash "kind:id"
# -> planned integration steps). ARGV: prefix, owner, limit, now, grace_s, steps limit, then the request's
# distinct "kind:id" members each followed by its planned steps. Returns {1, unfinished after, planned
# steps after, newly reserved members...} or {0, unfinished now, planned steps now}.
# The planned work counted is that of the members still reserved: an entry of the hash whose member has
# left the zset (finished, failed, deleted, dropped) is removed when the hash is summed, so the release
# paths need only the zset.
# A member costs one unless this owner holds a reservation for it already or its record is finished
# (shared: nothing runs). Check and reservation are one script, so concurrent submissions of one owner
# never pass the cap together. Over the cap, reservations that no longer hold work are dropped first
# (the record finished or failed, or has been missing for longer than grace_s: a reservation is made just
# before its record is created, and a record deleted by its last owner released its owner's already).
# Every member is claimed for the owner: its owners set and the owner's index of that kind.
RESERVE = """
local prefix, owner, limit, now, grace = ARGV[1], ARGV[2], tonumber(ARGV[3]), ARGV[4], tonumber(ARGV[5])
local steps_limit = tonumber(ARGV[6])
local members, steps = {}, {}
for i = 7, #ARGV, 2 do members[#members + 1] = ARGV[i]; steps[ARGV[i]] = tonumber(ARGV[i + 1]) end
-- planned steps of the members still reserved; entries of members no longer reserved are dropped
local function held_work()
  local total, gone = 0, {}
  local work = redis.call('HGETALL', KEYS[2])
  for i = 1, #work, 2 do
    if redis.call('ZSCORE', KEYS[1], work[i]) then total = total + tonumber(work[i + 1])
    else gone[#gone + 1] = work[i] end
  end
  for i = 1, #gone, 1000 do redis.call('HDEL', KEYS[2], unpack(gone, i, math.min(i + 999, #gone))) end
  return total
end
local function add_work(list)
  local total = 0
  for _, m in ipairs(list) do total = total + steps[m] end
  return total
end
-- variadic calls where the key is shared (a 5000-scenario batch is a handful of calls, not 5000 each)
local function costs()
  local out = {}
  for i = 1, #members, 1000 do
    local j = math.min(i + 999, #members)
    local held = redis.call('ZMSCORE', KEYS[1], unpack(members, i, j))
    for k = i, j do
      if not held[k - i + 1] and redis.call('HGET', prefix .. ':' .. members[k], 'status') ~= 'finished' then
        out[#out + 1] = members[k]
      end
    end
  end
  return out
end
local function zadd(key, list, nx)
  for i = 1, #list, 500 do
    local args = {}
    if nx then args[1] = 'NX' end
    for k = i, math.min(i + 499, #list) do args[#args + 1] = now; args[#args + 1] = list[k] end
    redis.call('ZADD', key, unpack(args))
  end
end
local add = costs()
local n = redis.call('ZCARD', KEYS[1])
local w = held_work()
if n + #add > limit or w + add_work(add) > steps_limit then
  local held = redis.call('ZRANGE', KEYS[1], 0, -1, 'WITHSCORES')
  for i = 1, #held, 2 do
    local s = redis.call('HGET', prefix .. ':' .. held[i], 'status')
    if s == 'finished' or s == 'failed' or (not s and tonumber(now) - tonumber(held[i + 1]) > grace) then
      redis.call('ZREM', KEYS[1], held[i])
    end
  end
  add = costs()
  n = redis.call('ZCARD', KEYS[1])
  w = held_work()
  if n + #add > limit or w + add_work(add) > steps_limit then return {0, n, w} end
end
zadd(KEYS[1], add, false)
for i = 1, #add, 500 do
  local args = {}
  for k = i, math.min(i + 499, #add) do args[#args + 1] = add[k]; args[#args + 1] = steps[add[k]] end
  redis.call('HSET', KEYS[2], unpack(args))
end
local by_kind = {}
for _, m in ipairs(members) do
  redis.call('SADD', prefix .. ':' .. m .. ':owners', owner)
  local kind = string.match(m, '^[^:]+')
  by_kind[kind] = by_kind[kind] or {}
  table.insert(by_kind[kind], m)
end
for kind, list in pairs(by_kind) do zadd(prefix .. ':owner:' .. owner .. ':index:' .. kind, list, true) end
local out = {1, n + #add, w + add_work(add)}
for _, m in ipairs(add) do out[#out + 1] = m end
return out
"""

# KEYS: the object's owners, the owner's index of its kind. ARGV: owner, member, now. Ownership without
# a reservation (a batch holds no work of its own: its scenarios hold the reservations).
CLAIM_OWNER = """
redis.call('SADD', KEYS[1], ARGV[1])
redis.call('ZADD', KEYS[2], 'NX', ARGV[3], ARGV[2])
return 1
"""

# KEYS: the object's owners, the owner's index of its kind, the owner's reservations. ARGV: owner,
# member, tombstone. Returns -1 when the object has no owners set (made before owners existed: shared,
# as it was), 0 when the owner does not own it, 1 when others still do (only this owner's claim goes),
# 2 when it was the last owner: the set is left holding the tombstone, so no one sees the object while
# the caller deletes it (then BURY).
DISOWN = """
if redis.call('EXISTS', KEYS[1]) == 0 then return -1 end
if redis.call('SREM', KEYS[1], ARGV[1]) == 0 then return 0 end
redis.call('ZREM', KEYS[2], ARGV[2])
redis.call('ZREM', KEYS[3], ARGV[2])
if redis.call('SCARD', KEYS[1]) - redis.call('SISMEMBER', KEYS[1], ARGV[3]) > 0 then return 1 end
redis.call('SADD', KEYS[1], ARGV[3])
return 2
"""

# KEYS: the object's owners. ARGV: tombstone. After the object is deleted: drop the set, unless an owner
# joined meanwhile (then only the tombstone goes).
BURY = """
if redis.call('SCARD', KEYS[1]) == 1 and redis.call('SISMEMBER', KEYS[1], ARGV[1]) == 1 then
  return redis.call('DEL', KEYS[1])
end
redis.call('SREM', KEYS[1], ARGV[1])
return 0
"""
