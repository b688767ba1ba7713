/* The header's version macros against the library linked in: aces_version()
 * must be ACES_VERSION, ACES_VERSION must be MAJOR * 10000 + MINOR * 100 +
 * PATCH, and aces_version_string() must start with "MAJOR.MINOR.PATCH".
 * Prints "version MAJOR.MINOR.PATCH number N string S" and exits non-zero
 * on a mismatch. */
#include <stdio.h>
#include <string.h>

#include "aces.h"

#if ACES_VERSION != ACES_VERSION_MAJOR * 10000 + ACES_VERSION_MINOR * 100 + ACES_VERSION_PATCH
#error "ACES_VERSION does not encode ACES_VERSION_MAJOR/MINOR/PATCH"
#endif

int main(void) {
    char triple[32];
    const char *s = aces_version_string();
    size_t n;
    uint32_t v = aces_version();

    n = (size_t)snprintf(triple, sizeof triple, "%u.%u.%u", (unsigned)ACES_VERSION_MAJOR,
                         (unsigned)ACES_VERSION_MINOR, (unsigned)ACES_VERSION_PATCH);
    printf("version %s number %lu string %s\n", triple, (unsigned long)v, s);
    if (v != ACES_VERSION) {
        printf("aces_version() %lu differs from ACES_VERSION %lu\n", (unsigned long)v,
               (unsigned long)ACES_VERSION);
        return 1;
    }
    if (strncmp(s, triple, n) != 0 || (s[n] != '\0' && s[n] != '-' && s[n] != '+')) {
        printf("aces_version_string() \"%s\" is not version %s\n", s, triple);
        return 1;
    }
    return 0;
}
