// C MuJoCo's batch API (mjbatch.h) as two XLA FFI calls: a Gymnasium-style env step and reset
// for many simulations of one model, inside the compiled program.
//
// A task is registered once per process (PiJaxMujocoRegister, from Python through ctypes) under
// a 64-bit key that the compiled program carries as an attribute: the model (as an MJB buffer),
// its frame skip, whether each step ends with mj_rnePostConstraint (Gymnasium's MujocoEnv does
// when the task reads cfrc_ext), the batch's thread count and the mjData fields the task reads.
//
// The state of a simulation is its mjSTATE_INTEGRATION row of float64 (mjtNum), carried by the
// program as twice as many uint32 (the program runs without float64): a call takes the rows in,
// runs, and gives the rows out with the fields the task reads in float32. So the program holds
// the whole state, a checkpoint holds it bit for bit, and the batch keeps none between calls.
//
//   step:  rows [..., 2 * nstate] u32, action [..., nu] f32
//          -> rows, then one f32 [..., size] per registered field
//          ctrl = action; mj_step frame_skip times; mj_rnePostConstraint if registered
//   reset: qpos [..., nq] f32, qvel [..., nv] f32 -> the same outputs
//          mj_resetData; qpos, qvel set; mj_forward (Gymnasium's reset and set_state)
//
// Leading dimensions (environments, seeds under vmap) are simulations of one batch call. A call
// takes a batch of that many simulations from a pool (several when XLA runs calls concurrently,
// one per device); results are bit-identical at any thread count (mjbatch.h).

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <type_traits>
#include <vector>

#include "mujoco/mjbatch.h"
#include "mujoco/mujoco.h"
#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

using U32 = ffi::Buffer<ffi::U32>;
using F32 = ffi::Buffer<ffi::F32>;
using U32Out = ffi::ResultBuffer<ffi::U32>;

// One readable field of mjData: where it is and how many mjtNum it holds.
struct FieldReader {
  const char* name;
  const mjtNum* (*address)(const mjModel* m, const mjData* d, int64_t* size);
};

template <typename T>
const mjtNum* AsNum(const T* field, int64_t count, int64_t* size) {
  if constexpr (std::is_same_v<T, mjtNum>) {
    *size = count;
    return field;
  } else {
    return nullptr;  // not a float field: not readable here
  }
}

#define X(type, name, nr, nc)                                                   \
  {#name, [](const mjModel* m, const mjData* d, int64_t* size) -> const mjtNum* { \
     return AsNum(d->name, static_cast<int64_t>(m->nr) * (nc), size);          \
   }},
#define XNV X
const FieldReader kFields[] = {MJDATA_POINTERS};
#undef XNV
#undef X

struct Task {
  mjModel* model = nullptr;
  int frame_skip = 1;
  bool rne_post_constraint = false;
  int nthread = 1;
  int nstate = 0;
  std::vector<const FieldReader*> fields;
  std::vector<int64_t> field_sizes;
};

// A batch of nsim simulations, used by one call at a time.
struct Slot {
  std::mutex in_use;
  mjBatch* batch = nullptr;
  ~Slot() {
    if (batch) mjb_deleteBatch(batch);
  }
};

std::mutex registry_mutex;
std::map<uint64_t, std::unique_ptr<Task>> tasks;
std::map<std::pair<uint64_t, int64_t>, std::vector<std::unique_ptr<Slot>>> pools;

const Task* FindTask(uint64_t key) {
  std::lock_guard<std::mutex> lock(registry_mutex);
  auto found = tasks.find(key);
  return found == tasks.end() ? nullptr : found->second.get();
}

// A batch of nsim simulations of m on nthread threads, or null with the batch API's reason.
mjBatch* MakeBatch(const mjModel* m, int64_t nsim, int nthread, std::string* error) {
  mjBatchConfig config;
  mjb_defaultConfig(&config);
  config.nthread = nthread;
  char message[1000] = "";
  mjBatch* batch = mjb_makeBatch(m, static_cast<int>(nsim), &config, message, sizeof(message));
  if (!batch) *error = std::string("the MuJoCo batch API refused the model: ") + message;
  return batch;
}

// A free batch of nsim simulations of the task, locked for the caller (made if none is free).
Slot* AcquireSlot(uint64_t key, const Task& task, int64_t nsim, std::string* error) {
  std::lock_guard<std::mutex> lock(registry_mutex);
  auto& pool = pools[{key, nsim}];
  for (auto& slot : pool) {
    if (slot->in_use.try_lock()) return slot.get();
  }
  mjBatch* batch = MakeBatch(task.model, nsim, task.nthread, error);
  if (!batch) return nullptr;
  pool.push_back(std::make_unique<Slot>());
  Slot* slot = pool.back().get();
  slot->batch = batch;
  slot->in_use.lock();
  return slot;
}

// What one simulation's function reads and writes.
struct CallArgs {
  const Task* task;
  const float* action;  // step: [nsim, nu]
  const float* qpos;    // reset: [nsim, nq]
  const float* qvel;    // reset: [nsim, nv]
  std::vector<float*> outputs;
};

void WriteFields(const mjModel* m, const mjData* d, int sim, const CallArgs& args) {
  for (size_t f = 0; f < args.task->fields.size(); ++f) {
    int64_t size = 0;
    const mjtNum* values = args.task->fields[f]->address(m, d, &size);
    float* out = args.outputs[f] + sim * size;
    for (int64_t i = 0; i < size; ++i) out[i] = static_cast<float>(values[i]);
  }
}

void StepOne(const mjModel* m, mjData* d, int sim, void* arg) {
  const CallArgs& args = *static_cast<CallArgs*>(arg);
  const float* action = args.action + static_cast<int64_t>(sim) * m->nu;
  for (int i = 0; i < m->nu; ++i) d->ctrl[i] = action[i];
  for (int k = 0; k < args.task->frame_skip; ++k) mj_step(m, d);
  if (args.task->rne_post_constraint) mj_rnePostConstraint(m, d);
  WriteFields(m, d, sim, args);
}

void ResetOne(const mjModel* m, mjData* d, int sim, void* arg) {
  const CallArgs& args = *static_cast<CallArgs*>(arg);
  mj_resetData(m, d);
  const float* qpos = args.qpos + static_cast<int64_t>(sim) * m->nq;
  const float* qvel = args.qvel + static_cast<int64_t>(sim) * m->nv;
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = qpos[i];
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = qvel[i];
  mj_forward(m, d);
  WriteFields(m, d, sim, args);
}

// Runs `one` on every simulation of a call: rows in (step) or none (reset), rows and fields out.
ffi::Error Run(uint64_t key, int64_t nsim, const uint32_t* rows_in, CallArgs* args, uint32_t* rows_out,
               ffi::RemainingRets fields, mjfBatchFunc one) {
  const Task* task = args->task;
  if (fields.size() != task->fields.size()) {
    return ffi::Error::InvalidArgument("mujoco batch: the call's outputs do not match the task's fields");
  }
  for (size_t f = 0; f < fields.size(); ++f) {
    auto out = fields.get<ffi::AnyBuffer>(f);
    if (!out.has_value() || (*out)->element_type() != ffi::F32 ||
        static_cast<int64_t>((*out)->element_count()) != nsim * task->field_sizes[f]) {
      return ffi::Error::InvalidArgument(std::string("mujoco batch: wrong output for field ") +
                                         task->fields[f]->name);
    }
    args->outputs.push_back(static_cast<float*>((*out)->untyped_data()));
  }
  if (nsim == 0) return ffi::Error::Success();
  std::string error;
  Slot* slot = AcquireSlot(key, *task, nsim, &error);
  if (!slot) return ffi::Error::Internal(error);
  const size_t row_bytes = sizeof(mjtNum) * task->nstate;
  mjtNum* state = mjb_state(slot->batch);
  if (rows_in) std::memcpy(state, rows_in, nsim * row_bytes);
  int failed = mjb_apply(slot->batch, nullptr, static_cast<int>(nsim), one, args, 1);
  std::memcpy(rows_out, state, nsim * row_bytes);
  std::string message;
  if (failed) {
    const int* status = mjb_status(slot->batch);
    for (int64_t sim = 0; sim < nsim; ++sim) {
      if (status[sim]) {
        message = "MuJoCo failed in " + std::to_string(failed) + " of " + std::to_string(nsim) +
                  " simulations; simulation " + std::to_string(sim) + ": " + mjb_error(slot->batch, sim);
        break;
      }
    }
  }
  slot->in_use.unlock();
  if (failed) return ffi::Error::Internal(message);
  return ffi::Error::Success();
}

// The simulations of an input [..., expected]: the product of its leading dimensions; *ok is
// whether its last dimension is `expected`.
int64_t Simulations(ffi::Span<const int64_t> dims, int64_t expected, bool* ok) {
  int64_t nsim = 1;
  for (size_t i = 0; i + 1 < dims.size(); ++i) nsim *= dims[i];
  *ok = dims.size() > 0 && dims.back() == expected;
  return nsim;
}

ffi::Error Step(uint64_t key, U32 rows, F32 action, U32Out rows_out, ffi::RemainingRets fields) {
  const Task* task = FindTask(key);
  if (!task) return ffi::Error::InvalidArgument("mujoco step: this process has not registered the task");
  bool rows_ok, action_ok;
  int64_t nsim = Simulations(rows.dimensions(), 2 * task->nstate, &rows_ok);
  int64_t nsim_action = Simulations(action.dimensions(), task->model->nu, &action_ok);
  if (!rows_ok || !action_ok || nsim != nsim_action) {
    return ffi::Error::InvalidArgument("mujoco step: expected rows [..., 2 * nstate] u32 and action [..., nu] f32");
  }
  CallArgs args{task, action.typed_data(), nullptr, nullptr, {}};
  return Run(key, nsim, rows.typed_data(), &args, rows_out->typed_data(), fields, StepOne);
}

ffi::Error Reset(uint64_t key, F32 qpos, F32 qvel, U32Out rows_out, ffi::RemainingRets fields) {
  const Task* task = FindTask(key);
  if (!task) return ffi::Error::InvalidArgument("mujoco reset: this process has not registered the task");
  bool qpos_ok, qvel_ok;
  int64_t nsim = Simulations(qpos.dimensions(), task->model->nq, &qpos_ok);
  int64_t nsim_qvel = Simulations(qvel.dimensions(), task->model->nv, &qvel_ok);
  if (!qpos_ok || !qvel_ok || nsim != nsim_qvel) {
    return ffi::Error::InvalidArgument("mujoco reset: expected qpos [..., nq] and qvel [..., nv] f32");
  }
  CallArgs args{task, nullptr, qpos.typed_data(), qvel.typed_data(), {}};
  return Run(key, nsim, nullptr, &args, rows_out->typed_data(), fields, ResetOne);
}

}  // namespace

// Registers a task under key (again: nothing changes). fields: names of mjData's float fields,
// comma-separated. Returns 0, or 1 with a message in error.
extern "C" int PiJaxMujocoRegister(uint64_t key, const void* model_buffer, int64_t model_size, int frame_skip,
                                   int rne_post_constraint, int nthread, const char* fields, char* error,
                                   int error_size) {
  auto fail = [&](const std::string& message) {
    std::snprintf(error, error_size, "%s", message.c_str());
    return 1;
  };
  std::lock_guard<std::mutex> lock(registry_mutex);
  if (tasks.count(key)) return 0;
  if (frame_skip < 1) return fail("frame_skip must be a positive integer");
  if (nthread < 1) return fail("the thread count must be a positive integer");
  auto task = std::make_unique<Task>();
  task->model = mj_loadModelBuffer(model_buffer, model_size);
  if (!task->model) return fail("MuJoCo could not load the model buffer");
  task->frame_skip = frame_skip;
  task->rne_post_constraint = rne_post_constraint != 0;
  task->nthread = nthread;
  task->nstate = mj_stateSize(task->model, mjSTATE_INTEGRATION);
  std::string refused;
  mjBatch* probe = MakeBatch(task->model, 1, 1, &refused);  // refused here, before anything compiles
  if (!probe) {
    mj_deleteModel(task->model);
    return fail(refused);
  }
  mjb_deleteBatch(probe);
  mjData* data = mj_makeData(task->model);
  std::string names(fields);
  for (size_t start = 0; start < names.size();) {
    size_t end = names.find(',', start);
    if (end == std::string::npos) end = names.size();
    std::string name = names.substr(start, end - start);
    start = end + 1;
    if (name.empty()) continue;
    const FieldReader* reader = nullptr;
    for (const auto& field : kFields) {
      if (name == field.name) reader = &field;
    }
    int64_t size = 0;
    if (!reader || !reader->address(task->model, data, &size)) {
      mj_deleteData(data);
      mj_deleteModel(task->model);
      return fail("mjData has no float field " + name);
    }
    task->fields.push_back(reader);
    task->field_sizes.push_back(size);
  }
  mj_deleteData(data);
  tasks[key] = std::move(task);
  return 0;
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(PiJaxMujocoStep, Step,
                              ffi::Ffi::Bind()
                                  .Attr<uint64_t>("task")
                                  .Arg<U32>()  // rows
                                  .Arg<F32>()  // action
                                  .Ret<U32>()  // rows
                                  .RemainingRets());

XLA_FFI_DEFINE_HANDLER_SYMBOL(PiJaxMujocoReset, Reset,
                              ffi::Ffi::Bind()
                                  .Attr<uint64_t>("task")
                                  .Arg<F32>()  // qpos
                                  .Arg<F32>()  // qvel
                                  .Ret<U32>()  // rows
                                  .RemainingRets());
