/*
 * The C side of bdpm's Embree 3 baseline (`bdpm_host::embree`, feature `embree`): one device
 * and one scene holding one triangle geometry, ray sets converted once into Embree's ray
 * layouts (single rays, 8- and 16-ray packets), and the trace loops that call rtcIntersect1/8/16
 * and rtcOccluded1/8/16 over a range of them. Rust never sees an Embree struct: the layouts live
 * here only, behind the opaque `bdpm_embree_scene` and `bdpm_embree_rays`.
 *
 * Errors: every call that can fail returns an `enum RTCError` code (RTC_ERROR_NONE = 0); the
 * device's error callback keeps the first message, read with bdpm_embree_scene_message.
 */
#define _POSIX_C_SOURCE 200809L

#include <embree3/rtcore.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define BDPM_MESSAGE_LEN 512

struct bdpm_embree_scene {
    RTCDevice device;
    RTCScene scene;
    /* First error reported by the device's callback (0 = none yet); set once. */
    int error_code;
    int message_claimed;
    char message[BDPM_MESSAGE_LEN];
};

struct bdpm_embree_rays {
    unsigned width;     /* 1, 8 or 16 */
    size_t n_rays;      /* rays of the caller's set (outputs are indexed by these) */
    size_t n_packets;   /* RTCRay / RTCRay8 / RTCRay16 items */
    void *rays;         /* aligned to 16 / 32 / 64 bytes */
    int *valid;         /* n_packets * width lane masks (-1 active, 0 not); NULL for width 1 */
    uint32_t *lanes;    /* n_packets * width ray indices (UINT32_MAX = inactive); NULL for 1 */
};

/* Keeps the first error message. The callback can run on Embree's build threads, hence the
 * one atomic claim; later errors only keep their code if none was recorded. */
static void bdpm_on_error(void *user, enum RTCError code, const char *str)
{
    struct bdpm_embree_scene *s = (struct bdpm_embree_scene *)user;
    int expected = 0;
    if (__atomic_compare_exchange_n(&s->message_claimed, &expected, 1, 0, __ATOMIC_ACQ_REL,
                                    __ATOMIC_ACQUIRE)) {
        if (str != NULL) {
            strncpy(s->message, str, BDPM_MESSAGE_LEN - 1);
            s->message[BDPM_MESSAGE_LEN - 1] = '\0';
        }
        __atomic_store_n(&s->error_code, (int)code, __ATOMIC_RELEASE);
    }
}

/* The error after an API call: the device's own (rtcGetDeviceError clears it), else what the
 * callback saw. */
static int bdpm_check(struct bdpm_embree_scene *s)
{
    enum RTCError e = rtcGetDeviceError(s->device);
    if (e != RTC_ERROR_NONE)
        return (int)e;
    return __atomic_load_n(&s->error_code, __ATOMIC_ACQUIRE);
}

void bdpm_embree_scene_free(struct bdpm_embree_scene *s)
{
    if (s == NULL)
        return;
    if (s->scene != NULL)
        rtcReleaseScene(s->scene);
    if (s->device != NULL)
        rtcReleaseDevice(s->device);
    free(s);
}

/*
 * Creates the device (with `config`, e.g. "" or "threads=1"), a scene (RTC_SCENE_FLAG_NONE,
 * build quality `quality`, an RTCBuildQuality) and one triangle geometry of `triangle_count`
 * triangles from `vertices` (9 floats per triangle: v0, v1, v2; vertex buffer of 3 vertices per
 * triangle, index buffer 0..3n, so primID = input index). Nothing is built yet: see
 * bdpm_embree_scene_commit.
 *
 * Returns an RTCError code. *out is set whenever the structure was allocated, also on error,
 * so the caller can read the message before freeing it; NULL if the device could not be made.
 */
int bdpm_embree_scene_new(const char *config, const float *vertices, size_t triangle_count,
                          int quality, struct bdpm_embree_scene **out)
{
    *out = NULL;
    struct bdpm_embree_scene *s = calloc(1, sizeof *s);
    if (s == NULL)
        return RTC_ERROR_OUT_OF_MEMORY;
    s->device = rtcNewDevice(config);
    if (s->device == NULL) {
        int e = (int)rtcGetDeviceError(NULL);
        free(s);
        return e != RTC_ERROR_NONE ? e : RTC_ERROR_UNKNOWN;
    }
    *out = s;
    rtcSetDeviceErrorFunction(s->device, bdpm_on_error, s);

    s->scene = rtcNewScene(s->device);
    if (s->scene == NULL) {
        int e = bdpm_check(s);
        return e != 0 ? e : RTC_ERROR_UNKNOWN;
    }
    rtcSetSceneFlags(s->scene, RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(s->scene, (enum RTCBuildQuality)quality);

    RTCGeometry g = rtcNewGeometry(s->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (g == NULL) {
        int e = bdpm_check(s);
        return e != 0 ? e : RTC_ERROR_UNKNOWN;
    }
    rtcSetGeometryBuildQuality(g, (enum RTCBuildQuality)quality);
    float *vb = (float *)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                 3 * sizeof(float), 3 * triangle_count);
    unsigned *ib = (unsigned *)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0,
                                                       RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                       triangle_count);
    if (vb == NULL || ib == NULL) {
        rtcReleaseGeometry(g);
        int e = bdpm_check(s);
        return e != 0 ? e : RTC_ERROR_OUT_OF_MEMORY;
    }
    memcpy(vb, vertices, 9 * sizeof(float) * triangle_count);
    for (size_t i = 0; i < 3 * triangle_count; i++)
        ib[i] = (unsigned)i;
    rtcCommitGeometry(g);
    rtcAttachGeometry(s->scene, g);
    rtcReleaseGeometry(g);
    return bdpm_check(s);
}

static double bdpm_seconds(clockid_t clock)
{
    struct timespec ts;
    if (clock_gettime(clock, &ts) != 0)
        return 0.0;
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Builds the BVH: rtcCommitScene, timed alone. *wall = its wall time, *cpu = the process's CPU
 * time over it (all threads: cpu / wall is about the number of build threads). */
int bdpm_embree_scene_commit(struct bdpm_embree_scene *s, double *wall, double *cpu)
{
    double c0 = bdpm_seconds(CLOCK_PROCESS_CPUTIME_ID);
    double w0 = bdpm_seconds(CLOCK_MONOTONIC);
    rtcCommitScene(s->scene);
    double w1 = bdpm_seconds(CLOCK_MONOTONIC);
    double c1 = bdpm_seconds(CLOCK_PROCESS_CPUTIME_ID);
    *wall = w1 - w0;
    *cpu = c1 - c0;
    return bdpm_check(s);
}

/* NUL-terminated first error message ("" if none). */
const char *bdpm_embree_scene_message(const struct bdpm_embree_scene *s)
{
    return s->message;
}

/* out[0] version (e.g. 31305), out[1..4] native ray4/8/16 support, out[4] tasking system
 * (0 internal, 1 TBB, 2 PPL), out[5] ray masks supported. */
void bdpm_embree_device_info(const struct bdpm_embree_scene *s, int64_t out[6])
{
    out[0] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_VERSION);
    out[1] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED);
    out[2] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED);
    out[3] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED);
    out[4] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_TASKING_SYSTEM);
    out[5] = (int64_t)rtcGetDeviceProperty(s->device, RTC_DEVICE_PROPERTY_RAY_MASK_SUPPORTED);
}

void bdpm_embree_rays_free(struct bdpm_embree_rays *r)
{
    if (r == NULL)
        return;
    free(r->rays);
    free(r->valid);
    free(r->lanes);
    free(r);
}

static void *bdpm_aligned(size_t align, size_t bytes)
{
    void *p = NULL;
    if (bytes == 0)
        bytes = align;
    if (posix_memalign(&p, align, bytes) != 0)
        return NULL;
    return p;
}

/* Ray `i` of the caller's flat array: origin xyz, direction xyz, tnear, tfar. */
#define BDPM_SET_RAY(dst, lane, src)                                                          \
    do {                                                                                      \
        (dst).org_x lane = (src)[0];                                                          \
        (dst).org_y lane = (src)[1];                                                          \
        (dst).org_z lane = (src)[2];                                                          \
        (dst).dir_x lane = (src)[3];                                                          \
        (dst).dir_y lane = (src)[4];                                                          \
        (dst).dir_z lane = (src)[5];                                                          \
        (dst).tnear lane = (src)[6];                                                          \
        (dst).tfar lane = (src)[7];                                                           \
        (dst).time lane = 0.0f;                                                               \
        (dst).mask lane = 0xFFFFFFFFu;                                                        \
        (dst).flags lane = 0u;                                                                \
    } while (0)

/* An inactive lane: never traced (its valid mask is 0), filled with an empty segment anyway. */
static const float bdpm_idle_ray[8] = {0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, -INFINITY};

/*
 * Converts `n_rays` rays (8 floats each: origin xyz, direction xyz, tnear, tfar) into Embree's
 * layout once: for width 1 an RTCRay per ray; for width 8 or 16, `n_packets` RTCRay8/RTCRay16
 * whose lane l of packet p is ray lanes[p * width + l] (UINT32_MAX = inactive). The caller has
 * checked every lane index < n_rays.
 */
int bdpm_embree_rays_new(const float *rays, size_t n_rays, unsigned width, const uint32_t *lanes,
                         size_t n_packets, struct bdpm_embree_rays **out)
{
    *out = NULL;
    if (!(width == 1 || width == 8 || width == 16) || (width != 1 && lanes == NULL))
        return RTC_ERROR_INVALID_ARGUMENT;
    struct bdpm_embree_rays *r = calloc(1, sizeof *r);
    if (r == NULL)
        return RTC_ERROR_OUT_OF_MEMORY;
    r->width = width;
    r->n_rays = n_rays;
    if (width == 1) {
        r->n_packets = n_rays;
        struct RTCRay *a = bdpm_aligned(16, n_rays * sizeof(struct RTCRay));
        if (a == NULL) {
            bdpm_embree_rays_free(r);
            return RTC_ERROR_OUT_OF_MEMORY;
        }
        r->rays = a;
        for (size_t i = 0; i < n_rays; i++) {
            BDPM_SET_RAY(a[i], , rays + 8 * i);
            a[i].id = (unsigned)i;
        }
        *out = r;
        return RTC_ERROR_NONE;
    }
    r->n_packets = n_packets;
    size_t n_lanes = n_packets * width;
    r->valid = bdpm_aligned(64, n_lanes * sizeof(int));
    r->lanes = bdpm_aligned(64, n_lanes * sizeof(uint32_t));
    if (width == 8)
        r->rays = bdpm_aligned(32, n_packets * sizeof(struct RTCRay8));
    else
        r->rays = bdpm_aligned(64, n_packets * sizeof(struct RTCRay16));
    if (r->valid == NULL || r->lanes == NULL || r->rays == NULL) {
        bdpm_embree_rays_free(r);
        return RTC_ERROR_OUT_OF_MEMORY;
    }
    memcpy(r->lanes, lanes, n_lanes * sizeof(uint32_t));
    for (size_t p = 0; p < n_packets; p++) {
        for (unsigned l = 0; l < width; l++) {
            uint32_t i = lanes[p * width + l];
            int active = i != UINT32_MAX && (size_t)i < n_rays;
            const float *src = active ? rays + 8 * (size_t)i : bdpm_idle_ray;
            r->valid[p * width + l] = active ? -1 : 0;
            if (width == 8) {
                struct RTCRay8 *a = (struct RTCRay8 *)r->rays;
                BDPM_SET_RAY(a[p], [l], src);
                a[p].id[l] = active ? i : 0u;
            } else {
                struct RTCRay16 *a = (struct RTCRay16 *)r->rays;
                BDPM_SET_RAY(a[p], [l], src);
                a[p].id[l] = active ? i : 0u;
            }
        }
    }
    *out = r;
    return RTC_ERROR_NONE;
}

static void bdpm_context(struct RTCIntersectContext *ctx, int coherent)
{
    rtcInitIntersectContext(ctx);
    ctx->flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
}

/*
 * The timed loops. What a fair benchmark does: the rays were converted to Embree's layout once,
 * before timing; each call here copies the stored ray (48, 384 or 768 bytes) into a local
 * RTCRayHit/RTCRay{,8,16} and resets geomID, because Embree overwrites tfar and the hit in
 * place, so a stored ray can only be traced again after that re-initialisation. That copy is
 * the same order of work as bdpm's kernels' per-ray set-up (they read a `Ray` and return a
 * fresh `Hit`). Outputs (`out_*`, indexed by the caller's ray index) may be NULL, as in timing.
 */

/* Closest hit over packets [first, first + count); returns the number of hits. */
uint64_t bdpm_embree_intersect(const struct bdpm_embree_scene *s, const struct bdpm_embree_rays *r,
                               size_t first, size_t count, int coherent, uint32_t *out_prim,
                               float *out_t)
{
    struct RTCIntersectContext ctx;
    bdpm_context(&ctx, coherent);
    uint64_t hits = 0;
    size_t end = first + count;
    if (r->width == 1) {
        const struct RTCRay *a = (const struct RTCRay *)r->rays;
        for (size_t i = first; i < end; i++) {
            struct RTCRayHit rh;
            rh.ray = a[i];
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(s->scene, &ctx, &rh);
            int hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
            hits += (uint64_t)hit;
            if (out_prim != NULL) {
                out_prim[i] = hit ? rh.hit.primID : UINT32_MAX;
                out_t[i] = hit ? rh.ray.tfar : INFINITY;
            }
        }
    } else if (r->width == 8) {
        const struct RTCRay8 *a = (const struct RTCRay8 *)r->rays;
        for (size_t p = first; p < end; p++) {
            struct RTCRayHit8 rh;
            const int *valid = r->valid + 8 * p;
            rh.ray = a[p];
            for (int l = 0; l < 8; l++) {
                rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
                rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect8(valid, s->scene, &ctx, &rh);
            for (int l = 0; l < 8; l++) {
                int hit = valid[l] != 0 && rh.hit.geomID[l] != RTC_INVALID_GEOMETRY_ID;
                hits += (uint64_t)hit;
                if (out_prim != NULL && valid[l] != 0) {
                    uint32_t i = r->lanes[8 * p + l];
                    out_prim[i] = hit ? rh.hit.primID[l] : UINT32_MAX;
                    out_t[i] = hit ? rh.ray.tfar[l] : INFINITY;
                }
            }
        }
    } else {
        const struct RTCRay16 *a = (const struct RTCRay16 *)r->rays;
        for (size_t p = first; p < end; p++) {
            struct RTCRayHit16 rh;
            const int *valid = r->valid + 16 * p;
            rh.ray = a[p];
            for (int l = 0; l < 16; l++) {
                rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
                rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect16(valid, s->scene, &ctx, &rh);
            for (int l = 0; l < 16; l++) {
                int hit = valid[l] != 0 && rh.hit.geomID[l] != RTC_INVALID_GEOMETRY_ID;
                hits += (uint64_t)hit;
                if (out_prim != NULL && valid[l] != 0) {
                    uint32_t i = r->lanes[16 * p + l];
                    out_prim[i] = hit ? rh.hit.primID[l] : UINT32_MAX;
                    out_t[i] = hit ? rh.ray.tfar[l] : INFINITY;
                }
            }
        }
    }
    return hits;
}

/* Occlusion over packets [first, first + count); returns the number of occluded rays (Embree
 * sets tfar = -inf on those). out_occluded[ray] = 1 or 0 when not NULL. */
uint64_t bdpm_embree_occluded(const struct bdpm_embree_scene *s, const struct bdpm_embree_rays *r,
                              size_t first, size_t count, int coherent, uint8_t *out_occluded)
{
    struct RTCIntersectContext ctx;
    bdpm_context(&ctx, coherent);
    uint64_t hits = 0;
    size_t end = first + count;
    if (r->width == 1) {
        const struct RTCRay *a = (const struct RTCRay *)r->rays;
        for (size_t i = first; i < end; i++) {
            struct RTCRay ray = a[i];
            rtcOccluded1(s->scene, &ctx, &ray);
            int hit = ray.tfar == -INFINITY;
            hits += (uint64_t)hit;
            if (out_occluded != NULL)
                out_occluded[i] = (uint8_t)hit;
        }
    } else if (r->width == 8) {
        const struct RTCRay8 *a = (const struct RTCRay8 *)r->rays;
        for (size_t p = first; p < end; p++) {
            struct RTCRay8 ray = a[p];
            const int *valid = r->valid + 8 * p;
            rtcOccluded8(valid, s->scene, &ctx, &ray);
            for (int l = 0; l < 8; l++) {
                int hit = valid[l] != 0 && ray.tfar[l] == -INFINITY;
                hits += (uint64_t)hit;
                if (out_occluded != NULL && valid[l] != 0)
                    out_occluded[r->lanes[8 * p + l]] = (uint8_t)hit;
            }
        }
    } else {
        const struct RTCRay16 *a = (const struct RTCRay16 *)r->rays;
        for (size_t p = first; p < end; p++) {
            struct RTCRay16 ray = a[p];
            const int *valid = r->valid + 16 * p;
            rtcOccluded16(valid, s->scene, &ctx, &ray);
            for (int l = 0; l < 16; l++) {
                int hit = valid[l] != 0 && ray.tfar[l] == -INFINITY;
                hits += (uint64_t)hit;
                if (out_occluded != NULL && valid[l] != 0)
                    out_occluded[r->lanes[16 * p + l]] = (uint8_t)hit;
            }
        }
    }
    return hits;
}
