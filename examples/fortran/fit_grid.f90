! egk from Fortran: build a curvilinear grid, fit one kernel per point on its cells, read the kernels
! back, export them, and write points and kernels to a text file (for tests/fortran_compare.c).
!
!   egk_fortran_example OUT.txt [KERNELS.csv]
program fit_grid
  use, intrinsic :: iso_c_binding
  use egk
  implicit none
  integer, parameter :: nx = 12, ny = 10, nz = 9, n = nx * ny * nz
  real(c_double), target :: xyz(3, n), values(n)
  type(c_ptr) :: context, ensemble
  type(egk_fit_options_t) :: options
  type(egk_fit_stats_t) :: stats
  type(egk_kernel_t) :: kernel
  type(egk_export_options_t) :: export_options
  integer(c_int) :: status
  integer(c_size_t) :: count, i
  integer :: p, q, r, m, unit
  character(len=1024) :: out_path, csv_path
  real(c_double) :: x, y, z

  if (command_argument_count() < 1) stop 'usage: egk_fortran_example OUT.txt [KERNELS.csv]'
  call get_command_argument(1, out_path)
  csv_path = 'fortran_kernels.csv'
  if (command_argument_count() >= 2) call get_command_argument(2, csv_path)

  ! The C structs and their Fortran twins must have one size (struct_size is C's sizeof).
  status = egk_fit_options_default(options)
  call check_size('egk_fit_options_t', options%struct_size, c_sizeof(options))
  status = egk_export_options_default(export_options)
  call check_size('egk_export_options_t', export_options%struct_size, c_sizeof(export_options))

  ! A curvilinear grid, i fastest (PLOT3D order).
  m = 0
  do r = 0, nz - 1
    do q = 0, ny - 1
      do p = 0, nx - 1
        m = m + 1
        x = real(p, c_double); y = real(q, c_double); z = real(r, c_double)
        xyz(1, m) = x + 0.3_c_double * sin(0.5_c_double * y)
        xyz(2, m) = y * (1.0_c_double + 0.04_c_double * x)
        xyz(3, m) = z + 0.2_c_double * sin(0.4_c_double * x + 0.3_c_double * y)
        values(m) = sin(0.3_c_double * xyz(1, m)) * cos(0.2_c_double * xyz(2, m))
      end do
    end do
  end do

  call ok(egk_context_create(context), 'context')
  ! Interleaved xyz(3, n): start at xyz(1,1), xyz(2,1), xyz(3,1) with a stride of 3 doubles = 24 bytes,
  ! borrowed, no copy (pass array elements, not sections such as xyz(1,:), which the compiler may copy
  ! into a temporary that is gone after the call).
  call ok(egk_context_set_points(context, xyz(1, 1), xyz(2, 1), xyz(3, 1), int(n, c_size_t), 24_c_size_t, &
                                 EGK_ARRAY_BORROW), 'points')
  call ok(egk_context_set_values(context, values, int(n, c_size_t), 0_c_size_t, EGK_ARRAY_BORROW), 'values')
  call ok(egk_context_set_structured(context, int(nx, c_size_t), int(ny, c_size_t), int(nz, c_size_t)), 'grid')
  options%topology = EGK_TOPOLOGY_CELLS
  call ok(egk_fit(context, options, ensemble), 'fit')
  stats%struct_size = c_sizeof(stats)
  call ok(egk_ensemble_get_stats(ensemble, stats), 'stats')
  call ok(egk_ensemble_count(ensemble, count), 'count')
  print '(a, i0, a, i0, a, es12.5, a, f7.3, a)', 'egk ', egk_version(), ': ', count, ' kernels, mean energy ', &
    stats%energy_mean, ', ', stats%seconds_total, ' s (' // egk_f_version_string() // ')'

  open (newunit=unit, file=trim(out_path), status='replace', action='write')
  write (unit, '(i0, 3(1x, i0))') count, nx, ny, nz
  kernel%struct_size = c_sizeof(kernel)
  do i = 0, count - 1
    call ok(egk_ensemble_get_kernel(ensemble, i, kernel), 'kernel')
    write (unit, '(4es26.17e3)') xyz(:, i + 1), values(i + 1)
    write (unit, '(18es26.17e3, 1x, i0)') kernel%center, kernel%value, kernel%axes, kernel%rotation, &
      kernel%energy, kernel%guide_radius, kernel%flags
  end do
  close (unit)

  ! Strings both ways: an export by name, and a refused one with its message.
  call ok(egk_f_export_file(ensemble, trim(csv_path), format='csv'), 'export')
  status = egk_f_export_file(ensemble, 'kernels.unknown-extension')
  if (status /= EGK_ERROR_NOT_FOUND) stop 'an unknown extension was not refused'
  print '(a)', 'refused as expected: ' // egk_f_last_error() // ' (' // egk_f_status_string(status) // ')'

  call egk_ensemble_release(ensemble)
  call egk_context_release(context)

contains

  subroutine ok(status, what)
    integer(c_int), intent(in) :: status
    character(len=*), intent(in) :: what
    if (status /= EGK_OK) then
      print '(a)', what // ' failed: ' // egk_f_last_error() // ' (' // egk_f_status_string(status) // ')'
      error stop 1
    end if
  end subroutine

  subroutine check_size(name, c_size, fortran_size)
    character(len=*), intent(in) :: name
    integer(c_size_t), intent(in) :: c_size, fortran_size
    if (c_size /= fortran_size) then
      print '(a, i0, a, i0)', name // ': C size ', c_size, ', Fortran size ', fortran_size
      error stop 1
    end if
  end subroutine

end program fit_grid
