"""The Lua scripts of ``app.storage``: each write a worker makes first checks that the record still exists
and still names the writing job, so a deleted record is never recreated and a superseded job never
overwrites its successor."""

# KEYS: record, pending. ARGV: pending member, then field/value pairs of the new record.
CREATE = """
if redis.call('EXISTS', KEYS[1]) == 1 then return 0 end
redis.call('HSET', KEYS[1], unpack(ARGV, 2))
redis.call('SADD', KEYS[2], ARGV[1])
return 1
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
# blob token ('' when the run stored no blobs), invalidation channel.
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
# failure kind, failure time ('' each when not known: the field is removed, so no stale value is left).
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
