// Run one SPIR-V compute shader on a Vulkan device (Mesa's lavapipe in the tests) and save its output.
//
//   compute [--device NAME] SHADER.spv ENTRY COUNT LOCAL_SIZE OUT_BYTES OUT_FILE [IN_FILE...]
//
// Storage buffers: IN_FILE k (raw bytes) at binding k, then the output buffer (OUT_BYTES bytes,
// filled with 0xFF first, which reads as NaN in float and double) at binding = number of inputs,
// all in descriptor set 0. A 4-byte push constant holds COUNT; the shader declares it as
//     [[vk::push_constant]] cbuffer Params { uint count; };
// and must return for ids >= count; it declares no other uniform buffer. The runner dispatches
// ceil(COUNT / LOCAL_SIZE) groups, waits, and writes the output buffer to OUT_FILE.
//
// Device: the first one, or the first whose name contains NAME (--device, else the environment
// variable SHH_VULKAN_DEVICE). Float64 and Int64 are enabled when the device has them; a shader that
// declares either capability fails with a clear message on a device that lacks it. The SPIR-V's
// local size must equal LOCAL_SIZE (when it is a literal).
//
// On stdout, one "key: value" per line: every device found, the device that ran, the milliseconds
// spent creating the pipeline and running the dispatch (a driver compiles the shader in one or the
// other: lavapipe at the first dispatch, and it caches the result on disk unless
// MESA_SHADER_CACHE_DISABLE=true).
// Any failing Vulkan call exits with status 1 and names the call and its VkResult.
#include <vulkan/vulkan.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

namespace {

[[noreturn]] void fail(const std::string& message) {
    std::fprintf(stderr, "compute: %s\n", message.c_str());
    std::exit(1);
}

void check(VkResult result, const char* call) {
    if (result != VK_SUCCESS) fail(std::string(call) + " failed with VkResult " + std::to_string(result));
}

std::vector<char> read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail("cannot read " + path);
    return std::vector<char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void write_file(const std::string& path, const void* data, std::size_t size) {
    std::ofstream out(path, std::ios::binary);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) fail("cannot write " + path);
}

double ms_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

// What the runner needs to know from the SPIR-V module: the capabilities it declares that are
// optional device features, whether it declares a uniform buffer (which the runner does not bind),
// and the literal local size of ENTRY (0 when it is a specialisation constant).
struct ShaderInfo {
    bool float64 = false;
    bool int64 = false;
    bool uniform_buffer = false;
    std::uint32_t local_size_x = 0;
};

ShaderInfo inspect(const std::vector<std::uint32_t>& words, const std::string& entry) {
    constexpr std::uint32_t kMagic = 0x07230203, kOpCapability = 17, kOpEntryPoint = 15,
                            kOpExecutionMode = 16, kOpTypePointer = 32, kOpVariable = 59, kOpDecorate = 71,
                            kCapFloat64 = 10, kCapInt64 = 11, kModeLocalSize = 17, kDecorationBlock = 2,
                            kStorageUniform = 2;
    if (words.size() < 5 || words[0] != kMagic) fail("not a SPIR-V module (bad magic number)");
    ShaderInfo info;
    std::uint32_t entry_id = UINT32_MAX;
    // A uniform buffer is a Block-decorated struct in Uniform storage (a storage buffer there is a
    // BufferBlock; from SPIR-V 1.3 it may be a Block in StorageBuffer storage instead).
    std::set<std::uint32_t> blocks, uniform_block_pointers;
    for (std::size_t i = 5; i < words.size();) {
        const std::uint32_t length = words[i] >> 16, opcode = words[i] & 0xFFFF;
        if (length == 0 || i + length > words.size()) fail("truncated SPIR-V module");
        const std::uint32_t* op = &words[i + 1];
        if (opcode == kOpCapability) {
            info.float64 |= op[0] == kCapFloat64;
            info.int64 |= op[0] == kCapInt64;
        } else if (opcode == kOpEntryPoint && length > 3 &&
                   std::strncmp(reinterpret_cast<const char*>(op + 2), entry.c_str(), 4 * (length - 3)) == 0) {
            entry_id = op[1];
        } else if (opcode == kOpExecutionMode && length >= 4 && op[0] == entry_id && op[1] == kModeLocalSize) {
            info.local_size_x = op[2];
        } else if (opcode == kOpDecorate && length >= 3 && op[1] == kDecorationBlock) {
            blocks.insert(op[0]);
        } else if (opcode == kOpTypePointer && length >= 4 && op[1] == kStorageUniform && blocks.count(op[2])) {
            uniform_block_pointers.insert(op[0]);
        } else if (opcode == kOpVariable && length >= 4) {
            info.uniform_buffer |= uniform_block_pointers.count(op[0]) > 0;
        }
        i += length;
    }
    if (entry_id == UINT32_MAX) fail("no entry point named '" + entry + "' in the SPIR-V module");
    // glslang ignores [[vk::push_constant]] on a plain global struct: count would land in a
    // uniform buffer ($Global) at binding 0, on top of the first storage buffer.
    if (info.uniform_buffer)
        fail("the shader declares a uniform buffer, which the runner does not bind: pass count as "
             "[[vk::push_constant]] cbuffer Params { uint count; };");
    return info;
}

std::string device_type(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated-gpu";
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete-gpu";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual-gpu";
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
        default: return "other";
    }
}

// A storage buffer in host-visible, host-coherent memory: simple, and fast enough for tests.
struct Buffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkDeviceSize size = 0;
    void* mapped = nullptr;
};

Buffer make_buffer(VkDevice device, const VkPhysicalDeviceMemoryProperties& memory, VkDeviceSize size) {
    Buffer b;
    b.size = size < 16 ? 16 : size;  // Vulkan forbids empty buffers; the shader never reads past count.
    VkBufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    info.size = b.size;
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(device, &info, nullptr, &b.buffer), "vkCreateBuffer");

    VkMemoryRequirements needs;
    vkGetBufferMemoryRequirements(device, b.buffer, &needs);
    const VkMemoryPropertyFlags wanted = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    std::uint32_t type = UINT32_MAX;
    for (std::uint32_t t = 0; t < memory.memoryTypeCount && type == UINT32_MAX; ++t)
        if ((needs.memoryTypeBits & (1u << t)) && (memory.memoryTypes[t].propertyFlags & wanted) == wanted) type = t;
    if (type == UINT32_MAX) fail("no host-visible, host-coherent memory type for a storage buffer");

    VkMemoryAllocateInfo alloc{};

    alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    alloc.allocationSize = needs.size;
    alloc.memoryTypeIndex = type;
    check(vkAllocateMemory(device, &alloc, nullptr, &b.memory), "vkAllocateMemory");
    check(vkBindBufferMemory(device, b.buffer, b.memory, 0), "vkBindBufferMemory");
    check(vkMapMemory(device, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory");
    return b;
}

struct Args {
    std::string device_name, shader, entry, out_file;
    std::uint32_t count = 0, local_size = 0;
    std::size_t out_bytes = 0;
    std::vector<std::string> inputs;
};

std::uint64_t number(const std::string& text, const char* what) {
    char* end = nullptr;
    const unsigned long long value = std::strtoull(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || text[0] == '-') fail(std::string(what) + " is not a number: " + text);
    return value;
}

Args parse(int argc, char** argv) {
    std::vector<std::string> rest;
    Args a;
    if (const char* env = std::getenv("SHH_VULKAN_DEVICE")) a.device_name = env;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--device") == 0 && i + 1 < argc) a.device_name = argv[++i];
        else rest.emplace_back(argv[i]);
    }
    if (rest.size() < 6)
        fail("usage: compute [--device NAME] SHADER.spv ENTRY COUNT LOCAL_SIZE OUT_BYTES OUT_FILE [IN_FILE...]");
    a.shader = rest[0];
    a.entry = rest[1];
    const std::uint64_t count = number(rest[2], "COUNT"), local_size = number(rest[3], "LOCAL_SIZE");
    if (count > UINT32_MAX || local_size == 0 || local_size > UINT32_MAX)
        fail("COUNT must fit in 32 bits and LOCAL_SIZE be positive");
    a.count = static_cast<std::uint32_t>(count);
    a.local_size = static_cast<std::uint32_t>(local_size);
    a.out_bytes = number(rest[4], "OUT_BYTES");
    a.out_file = rest[5];
    a.inputs.assign(rest.begin() + 6, rest.end());
    return a;
}

}  // namespace

int main(int argc, char** argv) {
    const Args args = parse(argc, argv);

    const std::vector<char> bytes = read_file(args.shader);
    if (bytes.size() % 4 != 0) fail(args.shader + ": size is not a multiple of 4 bytes");
    std::vector<std::uint32_t> code(bytes.size() / 4);
    std::memcpy(code.data(), bytes.data(), bytes.size());
    const ShaderInfo shader = inspect(code, args.entry);
    if (shader.local_size_x != 0 && shader.local_size_x != args.local_size)
        fail("LOCAL_SIZE is " + std::to_string(args.local_size) + " but the shader's numthreads is " +
             std::to_string(shader.local_size_x));

    // Instance and device.
    VkApplicationInfo app{};
    app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
    app.pApplicationName = "shh-compute";
    app.apiVersion = VK_API_VERSION_1_1;
    VkInstanceCreateInfo instance_info{};
    instance_info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
    instance_info.pApplicationInfo = &app;
    VkInstance instance;
    check(vkCreateInstance(&instance_info, nullptr, &instance), "vkCreateInstance");

    std::uint32_t n_devices = 0;
    check(vkEnumeratePhysicalDevices(instance, &n_devices, nullptr), "vkEnumeratePhysicalDevices");
    if (n_devices == 0) fail("no Vulkan device (is mesa-vulkan-drivers installed?)");
    std::vector<VkPhysicalDevice> devices(n_devices);
    check(vkEnumeratePhysicalDevices(instance, &n_devices, devices.data()), "vkEnumeratePhysicalDevices");

    VkPhysicalDevice physical = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties props{};
    for (VkPhysicalDevice d : devices) {
        VkPhysicalDeviceProperties p;
        vkGetPhysicalDeviceProperties(d, &p);
        std::printf("found: %s [%s]\n", p.deviceName, device_type(p.deviceType).c_str());
        if (physical == VK_NULL_HANDLE && std::strstr(p.deviceName, args.device_name.c_str())) {
            physical = d;
            props = p;
        }
    }
    if (physical == VK_NULL_HANDLE) fail("no Vulkan device whose name contains '" + args.device_name + "'");
    std::printf("device: %s [%s]\n", props.deviceName, device_type(props.deviceType).c_str());
    const auto groups = static_cast<std::uint32_t>((std::uint64_t{args.count} + args.local_size - 1) / args.local_size);
    if (groups > props.limits.maxComputeWorkGroupCount[0])
        fail(std::to_string(groups) + " work groups exceed the device's maxComputeWorkGroupCount[0] = " +
             std::to_string(props.limits.maxComputeWorkGroupCount[0]));

    VkPhysicalDeviceFeatures available;
    vkGetPhysicalDeviceFeatures(physical, &available);
    VkPhysicalDeviceFeatures enabled{};
    enabled.shaderFloat64 = available.shaderFloat64;
    enabled.shaderInt64 = available.shaderInt64;
    if (shader.float64 && !available.shaderFloat64)
        fail(std::string("the shader uses double (SPIR-V capability Float64) but ") + props.deviceName +
             " has no shaderFloat64");
    if (shader.int64 && !available.shaderInt64)
        fail(std::string("the shader uses 64-bit integers (SPIR-V capability Int64) but ") + props.deviceName +
             " has no shaderInt64");

    std::uint32_t n_families = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(physical, &n_families, nullptr);
    std::vector<VkQueueFamilyProperties> families(n_families);
    vkGetPhysicalDeviceQueueFamilyProperties(physical, &n_families, families.data());
    std::uint32_t family = UINT32_MAX;
    for (std::uint32_t f = 0; f < n_families && family == UINT32_MAX; ++f)
        if (families[f].queueFlags & VK_QUEUE_COMPUTE_BIT) family = f;
    if (family == UINT32_MAX) fail(std::string(props.deviceName) + " has no compute queue");

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queue_info{};
    queue_info.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
    queue_info.queueFamilyIndex = family;
    queue_info.queueCount = 1;
    queue_info.pQueuePriorities = &priority;
    VkDeviceCreateInfo device_info{};
    device_info.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
    device_info.queueCreateInfoCount = 1;
    device_info.pQueueCreateInfos = &queue_info;
    device_info.pEnabledFeatures = &enabled;
    VkDevice device;
    check(vkCreateDevice(physical, &device_info, nullptr, &device), "vkCreateDevice");
    VkQueue queue;
    vkGetDeviceQueue(device, family, 0, &queue);

    // Buffers: inputs at bindings 0..n-1, the output at binding n.
    VkPhysicalDeviceMemoryProperties memory;
    vkGetPhysicalDeviceMemoryProperties(physical, &memory);
    std::vector<Buffer> buffers;
    for (const std::string& path : args.inputs) {
        const std::vector<char> data = read_file(path);
        buffers.push_back(make_buffer(device, memory, data.size()));
        if (!data.empty()) std::memcpy(buffers.back().mapped, data.data(), data.size());
    }
    buffers.push_back(make_buffer(device, memory, args.out_bytes));
    Buffer& output = buffers.back();
    std::memset(output.mapped, 0xFF, output.size);
    const auto n_buffers = static_cast<std::uint32_t>(buffers.size());

    // Descriptor set 0 with one storage buffer per binding; a push constant for count.
    std::vector<VkDescriptorSetLayoutBinding> bindings(n_buffers);
    for (std::uint32_t k = 0; k < n_buffers; ++k)
        bindings[k] = {k, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
    VkDescriptorSetLayoutCreateInfo set_layout_info{};
    set_layout_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    set_layout_info.bindingCount = n_buffers;
    set_layout_info.pBindings = bindings.data();
    VkDescriptorSetLayout set_layout;
    check(vkCreateDescriptorSetLayout(device, &set_layout_info, nullptr, &set_layout), "vkCreateDescriptorSetLayout");

    const VkPushConstantRange push_range{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(std::uint32_t)};
    VkPipelineLayoutCreateInfo layout_info{};
    layout_info.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    layout_info.setLayoutCount = 1;
    layout_info.pSetLayouts = &set_layout;
    layout_info.pushConstantRangeCount = 1;
    layout_info.pPushConstantRanges = &push_range;
    VkPipelineLayout layout;
    check(vkCreatePipelineLayout(device, &layout_info, nullptr, &layout), "vkCreatePipelineLayout");

    const VkDescriptorPoolSize pool_size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, n_buffers};
    VkDescriptorPoolCreateInfo pool_info{};
    pool_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    pool_info.maxSets = 1;
    pool_info.poolSizeCount = 1;
    pool_info.pPoolSizes = &pool_size;
    VkDescriptorPool pool;
    check(vkCreateDescriptorPool(device, &pool_info, nullptr, &pool), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo set_info{};
    set_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
    set_info.descriptorPool = pool;
    set_info.descriptorSetCount = 1;
    set_info.pSetLayouts = &set_layout;
    VkDescriptorSet set;
    check(vkAllocateDescriptorSets(device, &set_info, &set), "vkAllocateDescriptorSets");

    std::vector<VkDescriptorBufferInfo> buffer_infos(n_buffers);
    std::vector<VkWriteDescriptorSet> writes(n_buffers);
    for (std::uint32_t k = 0; k < n_buffers; ++k) {
        buffer_infos[k] = {buffers[k].buffer, 0, VK_WHOLE_SIZE};
        writes[k] = {};
        writes[k].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
        writes[k].dstSet = set;
        writes[k].dstBinding = k;
        writes[k].descriptorCount = 1;
        writes[k].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        writes[k].pBufferInfo = &buffer_infos[k];
    }
    vkUpdateDescriptorSets(device, n_buffers, writes.data(), 0, nullptr);

    // The pipeline: the driver compiles the shader here.
    const auto compile_start = std::chrono::steady_clock::now();
    VkShaderModuleCreateInfo module_info{};
    module_info.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    module_info.codeSize = bytes.size();
    module_info.pCode = code.data();
    VkShaderModule module;
    check(vkCreateShaderModule(device, &module_info, nullptr, &module), "vkCreateShaderModule");
    VkComputePipelineCreateInfo pipeline_info{};
    pipeline_info.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
    pipeline_info.stage = {};
    pipeline_info.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    pipeline_info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    pipeline_info.stage.module = module;
    pipeline_info.stage.pName = args.entry.c_str();
    pipeline_info.layout = layout;
    VkPipeline pipeline;
    check(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipeline_info, nullptr, &pipeline),
          "vkCreateComputePipelines");
    std::printf("pipeline_ms: %.1f\n", ms_since(compile_start));

    // Record, submit, wait.
    VkCommandPoolCreateInfo command_pool_info{};
    command_pool_info.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
    command_pool_info.queueFamilyIndex = family;
    VkCommandPool command_pool;
    check(vkCreateCommandPool(device, &command_pool_info, nullptr, &command_pool), "vkCreateCommandPool");
    VkCommandBufferAllocateInfo command_info{};
    command_info.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
    command_info.commandPool = command_pool;
    command_info.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    command_info.commandBufferCount = 1;
    VkCommandBuffer commands;
    check(vkAllocateCommandBuffers(device, &command_info, &commands), "vkAllocateCommandBuffers");

    VkCommandBufferBeginInfo begin{};

    begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(commands, &begin), "vkBeginCommandBuffer");
    vkCmdBindPipeline(commands, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline);
    vkCmdBindDescriptorSets(commands, VK_PIPELINE_BIND_POINT_COMPUTE, layout, 0, 1, &set, 0, nullptr);
    vkCmdPushConstants(commands, layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(args.count), &args.count);
    vkCmdDispatch(commands, groups, 1, 1);
    // Make the shader's writes visible to the host read after the fence.
    VkMemoryBarrier barrier{};
    barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(commands, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier,
                         0, nullptr, 0, nullptr);
    check(vkEndCommandBuffer(commands), "vkEndCommandBuffer");

    VkFenceCreateInfo fence_info{};

    fence_info.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
    VkFence fence;
    check(vkCreateFence(device, &fence_info, nullptr, &fence), "vkCreateFence");
    VkSubmitInfo submit{};
    submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &commands;
    const auto run_start = std::chrono::steady_clock::now();
    check(vkQueueSubmit(queue, 1, &submit, fence), "vkQueueSubmit");
    check(vkWaitForFences(device, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    std::printf("dispatch_ms: %.1f\n", ms_since(run_start));

    write_file(args.out_file, output.mapped, args.out_bytes);

    // Tear down in reverse order of creation.
    vkDestroyFence(device, fence, nullptr);
    vkDestroyCommandPool(device, command_pool, nullptr);
    vkDestroyPipeline(device, pipeline, nullptr);
    vkDestroyShaderModule(device, module, nullptr);
    vkDestroyDescriptorPool(device, pool, nullptr);
    vkDestroyPipelineLayout(device, layout, nullptr);
    vkDestroyDescriptorSetLayout(device, set_layout, nullptr);
    for (Buffer& b : buffers) {
        vkUnmapMemory(device, b.memory);
        vkDestroyBuffer(device, b.buffer, nullptr);
        vkFreeMemory(device, b.memory, nullptr);
    }
    vkDestroyDevice(device, nullptr);
    vkDestroyInstance(instance, nullptr);
    return 0;
}
