/* The parts of the Embree 3 API that its headers only offer as inline functions. */
#include <embree3/rtcore.h>

void halfway_rtc_init_intersect_context(struct RTCIntersectContext* context)
{
    rtcInitIntersectContext(context);
}

unsigned int halfway_rtc_invalid_geometry_id(void)
{
    return RTC_INVALID_GEOMETRY_ID;
}
