! Fortran binding of egk's C ABI (egk.h): module egk.
!
! bind(C) interfaces over the C functions (names as in C) and bind(C) derived types laid out exactly as
! the C structs (egk_fit_options_t, egk_kernel_t, egk_fit_stats_t, egk_export_options_t); fill them with
! the *_default functions, which also set struct_size (egk_fit_options_default and
! egk_export_options_default bind the C _default_v2 functions, for today's structs). Handles are type(c_ptr). Strings: the egk_f_*
! module procedures take Fortran character(len=*) arguments (trailing blanks trimmed) and return
! allocatable strings. Arrays are passed by reference: with EGK_ARRAY_BORROW they must stay allocated and
! unchanged until the context is released (declare them target); EGK_ARRAY_COPY copies them.
! Cell indices (egk_context_set_tetrahedra) are 0-based, as in C. Compiled with gfortran: the .mod file is
! specific to the compiler version that built it (Debian 12: gfortran 12).
module egk
  use, intrinsic :: iso_c_binding
  implicit none
  private :: c_string, fortran_string

  ! Status codes (egk_status)
  integer(c_int), parameter :: EGK_OK = 0, EGK_ERROR_INVALID_ARGUMENT = 1, EGK_ERROR_NULL_POINTER = 2, &
                               EGK_ERROR_STRUCT_SIZE = 3, EGK_ERROR_TOO_FEW_POINTS = 4, &
                               EGK_ERROR_DEGENERATE = 5, EGK_ERROR_NONFINITE = 6, EGK_ERROR_CANCELLED = 7, &
                               EGK_ERROR_OUT_OF_MEMORY = 8, EGK_ERROR_IO = 9, EGK_ERROR_FORMAT = 10, &
                               EGK_ERROR_PLUGIN = 11, EGK_ERROR_NOT_FOUND = 12, EGK_ERROR_OUT_OF_RANGE = 13, &
                               EGK_ERROR_INTERNAL = 14
  ! egk_array_mode, egk_method, egk_energy, egk_topology
  integer(c_int), parameter :: EGK_ARRAY_BORROW = 0, EGK_ARRAY_COPY = 1
  integer(c_int), parameter :: EGK_METHOD_LM = 0, EGK_METHOD_PRAXIS = 1, EGK_METHOD_PCA = 2, &
                               EGK_METHOD_ISOTROPIC = 3
  integer(c_int), parameter :: EGK_ENERGY_DEFAULT = 0, EGK_ENERGY_PAPER = 1
  integer(c_int), parameter :: EGK_TOPOLOGY_AUTO = 0, EGK_TOPOLOGY_DELAUNAY = 1, EGK_TOPOLOGY_CELLS = 2
  ! Kernel flags (bits of egk_kernel_t%flags)
  integer(c_int32_t), parameter :: EGK_KERNEL_DUPLICATE = 1, EGK_KERNEL_PCA_FALLBACK = 2, &
                                   EGK_KERNEL_BOUNDED = 4, EGK_KERNEL_DEGENERATE = 8, &
                                   EGK_KERNEL_BOUNDARY = 16, EGK_KERNEL_FAR_GUIDE = 32, &
                                   EGK_KERNEL_GHOST_POINT = 64, EGK_KERNEL_FLATTENED = 128
  integer(c_int), parameter :: EGK_TERMS_PLAIN = 0, EGK_TERMS_FIRST_ORDER = 1, EGK_TERMS_INTERPOLATING = 2

  type, bind(C) :: egk_fit_options_t
    integer(c_size_t) :: struct_size
    integer(c_int) :: method, energy, topology
    integer(c_int) :: threads ! unsigned in C
    real(c_double) :: far_factor, axis_bound, penalty, tolerance
    integer(c_int) :: max_iterations, restarts
    type(c_funptr) :: progress
    type(c_ptr) :: progress_user_data
    integer(c_int) :: ghosts
    type(c_ptr) :: warm_start ! an egk ensemble or c_null_ptr
    integer(c_int) :: refine, terms ! EGK_TERMS_*
    integer(c_int) :: compact
  end type

  type, bind(C) :: egk_kernel_t
    integer(c_size_t) :: struct_size
    real(c_double) :: center(3), value
    real(c_double) :: rotation(9) ! R row-major: rotation(3*r + c + 1) = R(r+1, c+1)
    real(c_double) :: axes(3), quadric(9)
    real(c_double) :: energy, initial_energy, paper_energy, guide_radius
    integer(c_int32_t) :: guide_count, flags
    real(c_double) :: amplitude
    integer(c_int32_t) :: iterations
    real(c_double) :: coefficient, gradient(3)
  end type

  type, bind(C) :: egk_fit_stats_t
    integer(c_size_t) :: struct_size, points, unique_points, tetrahedra
    integer(c_int) :: topology, method, energy, threads
    real(c_double) :: seconds_triangulate, seconds_guides, seconds_fit, seconds_total
    real(c_double) :: energy_mean, energy_median, paper_energy_mean, initial_energy_mean
    integer(c_size_t) :: fallbacks, degenerate, bounded, boundary, far_guides, ghosts
    integer(c_int) :: refined
    integer(c_size_t) :: ghost_points, iterations
    integer(c_int) :: terms, sweeps
    real(c_double) :: seconds_terms, residual_before, residual_after
    integer(c_size_t) :: flat_gradients, pulled_in, flattened, oversized
    real(c_double) :: median_spacing
  end type

  type, bind(C) :: egk_export_options_t
    integer(c_size_t) :: struct_size
    type(c_ptr) :: format ! set through egk_f_export_file's format argument
    real(c_double) :: voxel_size, threshold
    integer(c_int) :: inside_only
    real(c_double) :: cutoff
    integer(c_int) :: threads
    integer(c_size_t) :: every
    real(c_double) :: value_min, value_max, region_min(3), region_max(3)
    integer(c_int) :: gltf_instancing, sphere_rings, sphere_segments
    real(c_double) :: iso_level
    type(c_funptr) :: progress ! egk_progress_callback: a bind(C) function, c_funloc(f); default null
    type(c_ptr) :: progress_user_data
    integer(c_int) :: gltf_splats ! glb: 1 = KHR_gaussian_splatting points, 0 = ellipsoid meshes (default)
  end type

  type, bind(C) :: egk_read_options_t
    integer(c_size_t) :: struct_size
    type(c_ptr) :: format, aux_path, variable
  end type

  type, bind(C) :: egk_load_options_t
    integer(c_size_t) :: struct_size
    type(c_ptr) :: format ! set through egk_f_ensemble_load's format argument
  end type

  interface
    function egk_version() bind(C, name="egk_version") result(version)
      import :: c_int
      integer(c_int) :: version ! unsigned in C: major*10000 + minor*100 + patch
    end function
    function egk_context_create(context) bind(C, name="egk_context_create") result(status)
      import :: c_int, c_ptr
      type(c_ptr), intent(out) :: context
      integer(c_int) :: status
    end function
    subroutine egk_context_release(context) bind(C, name="egk_context_release")
      import :: c_ptr
      type(c_ptr), value :: context
    end subroutine
    function egk_context_set_points(context, x, y, z, count, stride_bytes, mode) &
        bind(C, name="egk_context_set_points") result(status)
      import :: c_int, c_ptr, c_double, c_size_t
      type(c_ptr), value :: context
      real(c_double), intent(in) :: x(*), y(*), z(*)
      integer(c_size_t), value :: count, stride_bytes
      integer(c_int), value :: mode
      integer(c_int) :: status
    end function
    function egk_context_set_values(context, values, count, stride_bytes, mode) &
        bind(C, name="egk_context_set_values") result(status)
      import :: c_int, c_ptr, c_double, c_size_t
      type(c_ptr), value :: context
      real(c_double), intent(in) :: values(*)
      integer(c_size_t), value :: count, stride_bytes
      integer(c_int), value :: mode
      integer(c_int) :: status
    end function
    function egk_context_set_ghost_points(context, flags, count, stride_bytes, mode) &
        bind(C, name="egk_context_set_ghost_points") result(status)
      import :: c_int, c_ptr, c_signed_char, c_size_t
      type(c_ptr), value :: context
      integer(c_signed_char), intent(in) :: flags(*) ! non-zero: a ghost (halo) point
      integer(c_size_t), value :: count, stride_bytes
      integer(c_int), value :: mode
      integer(c_int) :: status
    end function
    function egk_context_set_tetrahedra(context, indices, tet_count, mode) &
        bind(C, name="egk_context_set_tetrahedra") result(status)
      import :: c_int, c_ptr, c_int64_t, c_size_t
      type(c_ptr), value :: context
      integer(c_int64_t), intent(in) :: indices(*) ! 4 per tetrahedron, 0-based
      integer(c_size_t), value :: tet_count
      integer(c_int), value :: mode
      integer(c_int) :: status
    end function
    function egk_context_set_structured(context, nx, ny, nz) bind(C, name="egk_context_set_structured") &
        result(status)
      import :: c_int, c_ptr, c_size_t
      type(c_ptr), value :: context
      integer(c_size_t), value :: nx, ny, nz
      integer(c_int) :: status
    end function
    function egk_fit_options_default(options) bind(C, name="egk_fit_options_default_v2") result(status)
      import :: c_int, egk_fit_options_t
      type(egk_fit_options_t), intent(out) :: options
      integer(c_int) :: status
    end function
    function egk_fit(context, options, ensemble) bind(C, name="egk_fit") result(status)
      import :: c_int, c_ptr, egk_fit_options_t
      type(c_ptr), value :: context
      type(egk_fit_options_t), intent(in) :: options
      type(c_ptr), intent(out) :: ensemble
      integer(c_int) :: status
    end function
    subroutine egk_ensemble_release(ensemble) bind(C, name="egk_ensemble_release")
      import :: c_ptr
      type(c_ptr), value :: ensemble
    end subroutine
    function egk_ensemble_count(ensemble, count) bind(C, name="egk_ensemble_count") result(status)
      import :: c_int, c_ptr, c_size_t
      type(c_ptr), value :: ensemble
      integer(c_size_t), intent(out) :: count
      integer(c_int) :: status
    end function
    ! index is 0-based, as in C; set kernel%struct_size = c_sizeof(kernel) first.
    function egk_ensemble_get_kernel(ensemble, index, kernel) bind(C, name="egk_ensemble_get_kernel") &
        result(status)
      import :: c_int, c_ptr, c_size_t, egk_kernel_t
      type(c_ptr), value :: ensemble
      integer(c_size_t), value :: index
      type(egk_kernel_t), intent(inout) :: kernel
      integer(c_int) :: status
    end function
    function egk_ensemble_get_stats(ensemble, stats) bind(C, name="egk_ensemble_get_stats") result(status)
      import :: c_int, c_ptr, egk_fit_stats_t
      type(c_ptr), value :: ensemble
      type(egk_fit_stats_t), intent(inout) :: stats
      integer(c_int) :: status
    end function
    function egk_ensemble_set_values(ensemble, values, count, stride_bytes) &
        bind(C, name="egk_ensemble_set_values") result(status)
      import :: c_int, c_ptr, c_double, c_size_t
      type(c_ptr), value :: ensemble
      real(c_double), intent(in) :: values(*)
      integer(c_size_t), value :: count, stride_bytes
      integer(c_int) :: status
    end function
    function egk_export_options_default(options) bind(C, name="egk_export_options_default_v2") result(status)
      import :: c_int, egk_export_options_t
      type(egk_export_options_t), intent(out) :: options
      integer(c_int) :: status
    end function
    function egk_read_options_default(options) bind(C, name="egk_read_options_default") result(status)
      import :: c_int, egk_read_options_t
      type(egk_read_options_t), intent(out) :: options
      integer(c_int) :: status
    end function
    function egk_load_options_default(options) bind(C, name="egk_load_options_default") result(status)
      import :: c_int, egk_load_options_t
      type(egk_load_options_t), intent(out) :: options
      integer(c_int) :: status
    end function
    function c_ensemble_load(context, path, options, fit_options, ensemble) bind(C, name="egk_ensemble_load") &
        result(status)
      import :: c_int, c_ptr, c_char, egk_load_options_t
      type(c_ptr), value :: context
      character(kind=c_char), intent(in) :: path(*)
      type(egk_load_options_t), intent(in) :: options
      type(c_ptr), value :: fit_options ! c_loc of an egk_fit_options_t, or c_null_ptr
      type(c_ptr), intent(out) :: ensemble
      integer(c_int) :: status
    end function
    function c_export_file(ensemble, path, options) bind(C, name="egk_export_file") result(status)
      import :: c_int, c_ptr, c_char, egk_export_options_t
      type(c_ptr), value :: ensemble
      character(kind=c_char), intent(in) :: path(*)
      type(egk_export_options_t), intent(in) :: options
      integer(c_int) :: status
    end function
    function c_read_file(context, path, options) bind(C, name="egk_read_file") result(status)
      import :: c_int, c_ptr, c_char, egk_read_options_t
      type(c_ptr), value :: context
      character(kind=c_char), intent(in) :: path(*)
      type(egk_read_options_t), intent(in) :: options
      integer(c_int) :: status
    end function
    function c_status_string(status) bind(C, name="egk_status_string") result(text)
      import :: c_int, c_ptr
      integer(c_int), value :: status
      type(c_ptr) :: text
    end function
    function c_last_error_message() bind(C, name="egk_last_error_message") result(text)
      import :: c_ptr
      type(c_ptr) :: text
    end function
    function c_version_string() bind(C, name="egk_version_string") result(text)
      import :: c_ptr
      type(c_ptr) :: text
    end function
    function c_strlen(text) bind(C, name="strlen") result(length)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: text
      integer(c_size_t) :: length
    end function
  end interface

contains

  ! A NUL-terminated copy of a Fortran string (trailing blanks dropped).
  function c_string(text) result(copy)
    character(len=*), intent(in) :: text
    character(kind=c_char, len=:), allocatable :: copy
    copy = trim(text) // c_null_char
  end function

  ! A Fortran copy of a NUL-terminated C string ('' for a NULL pointer).
  function fortran_string(pointer) result(text)
    type(c_ptr), intent(in) :: pointer
    character(len=:), allocatable :: text
    character(kind=c_char), pointer :: chars(:)
    integer(c_size_t) :: n, i
    if (.not. c_associated(pointer)) then
      text = ''
      return
    end if
    n = c_strlen(pointer)
    call c_f_pointer(pointer, chars, [n])
    allocate (character(len=n) :: text)
    do i = 1, n
      text(i:i) = chars(i)
    end do
  end function

  function egk_f_status_string(status) result(text)
    integer(c_int), intent(in) :: status
    character(len=:), allocatable :: text
    text = fortran_string(c_status_string(status))
  end function

  ! The calling thread's last error message ('' if the last call succeeded).
  function egk_f_last_error() result(text)
    character(len=:), allocatable :: text
    text = fortran_string(c_last_error_message())
  end function

  function egk_f_version_string() result(text)
    character(len=:), allocatable :: text
    text = fortran_string(c_version_string())
  end function

  ! egk_export_file with a Fortran path; format (optional) names the exporter, else the extension does.
  function egk_f_export_file(ensemble, path, options, format) result(status)
    type(c_ptr), intent(in) :: ensemble
    character(len=*), intent(in) :: path
    type(egk_export_options_t), intent(in), optional :: options
    character(len=*), intent(in), optional :: format
    integer(c_int) :: status
    type(egk_export_options_t) :: settings
    character(kind=c_char, len=:), allocatable, target :: format_copy
    if (present(options)) then
      settings = options
    else
      status = egk_export_options_default(settings)
    end if
    settings%format = c_null_ptr
    if (present(format)) then
      format_copy = c_string(format)
      settings%format = c_loc(format_copy)
    end if
    status = c_export_file(ensemble, c_string(path), settings)
  end function

  ! egk_read_file with Fortran strings: aux_path (a PLOT3D q file), variable, format are optional.
  function egk_f_read_file(context, path, aux_path, variable, format) result(status)
    type(c_ptr), intent(in) :: context
    character(len=*), intent(in) :: path
    character(len=*), intent(in), optional :: aux_path, variable, format
    integer(c_int) :: status
    type(egk_read_options_t) :: options
    character(kind=c_char, len=:), allocatable, target :: aux_copy, variable_copy, format_copy
    status = egk_read_options_default(options)
    if (present(aux_path)) then
      aux_copy = c_string(aux_path)
      options%aux_path = c_loc(aux_copy)
    end if
    if (present(variable)) then
      variable_copy = c_string(variable)
      options%variable = c_loc(variable_copy)
    end if
    if (present(format)) then
      format_copy = c_string(format)
      options%format = c_loc(format_copy)
    end if
    status = c_read_file(context, c_string(path), options)
  end function

  ! egk_ensemble_load with a Fortran path: the kernels of a kernel CSV (or another kernel reader's file)
  ! for the context's points. options (optional) are the fit options whose topology and threads build the
  ! mesh; format (optional) names the kernel reader, else the extension does.
  function egk_f_ensemble_load(context, path, ensemble, options, format) result(status)
    type(c_ptr), intent(in) :: context
    character(len=*), intent(in) :: path
    type(c_ptr), intent(out) :: ensemble
    type(egk_fit_options_t), intent(in), target, optional :: options
    character(len=*), intent(in), optional :: format
    integer(c_int) :: status
    type(egk_load_options_t) :: load
    type(c_ptr) :: fit
    character(kind=c_char, len=:), allocatable, target :: format_copy
    status = egk_load_options_default(load)
    if (present(format)) then
      format_copy = c_string(format)
      load%format = c_loc(format_copy)
    end if
    fit = c_null_ptr
    if (present(options)) fit = c_loc(options)
    status = c_ensemble_load(context, c_string(path), load, fit, ensemble)
  end function

end module egk
